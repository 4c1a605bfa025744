// Expecting an InputError in the one-line "PATH: description" form the readers promise.
#pragma once

#include <gtest/gtest.h>

#include <exception>
#include <functional>
#include <string>

#include "warpcubes/error.hpp"

namespace warpcubes::testing {

/// Runs `fn`, expects InputError, checks the one-line "PATH: ..." form, and returns the message.
inline std::string input_error(const std::string& path, const std::function<void()>& fn) {
    try {
        fn();
    } catch (const InputError& e) {
        const std::string msg = e.what();
        EXPECT_EQ(msg.rfind(path + ": ", 0), 0u) << msg;
        EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
        return msg;
    } catch (const std::exception& e) {
        ADD_FAILURE() << "expected InputError, got: " << e.what();
        return {};
    }
    ADD_FAILURE() << "expected InputError for " << path;
    return {};
}

} // namespace warpcubes::testing

#define EXPECT_INPUT_ERROR(path, statement, fragment)                                                        \
    do {                                                                                                     \
        const std::string message_ = ::warpcubes::testing::input_error(path, [&] { (void)(statement); });    \
        EXPECT_NE(message_.find(fragment), std::string::npos) << "message: " << message_;                    \
    } while (0)

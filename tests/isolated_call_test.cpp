// run_isolated: what a child process returns, throws, or dies of reaches the caller as a result or a
// one-line error naming the item the child was on.
#include <gtest/gtest.h>

#include <unistd.h>

#include <csignal>
#include <cstdlib>
#include <string>
#include <vector>

#include "isolated_call.hpp"
#include "warpcubes/error.hpp"

using warpcubes::InputError;
using warpcubes::detail::run_isolated;

namespace {

std::string name(std::size_t k) {
    return "file" + std::to_string(k);
}

std::string error_of(const std::function<std::string(std::size_t)>& work, std::size_t count = 3,
                     double seconds = 10) {
    try {
        run_isolated(count, name, "TestLib", seconds, work);
    } catch (const InputError& e) {
        return e.what();
    }
    return "(no error)";
}

} // namespace

TEST(IsolatedCall, ResultsComeBackInOrder) {
    const auto results = run_isolated(4, name, "TestLib", 10, [](std::size_t k) {
        return std::string(k * 100000, char('a' + k)); // up to 300 kB: several pipe buffers
    });
    ASSERT_EQ(results.size(), 4u);
    for (std::size_t k = 0; k < 4; ++k) EXPECT_EQ(results[k], std::string(k * 100000, char('a' + k)));
}

TEST(IsolatedCall, AnInputErrorKeepsItsMessage) {
    EXPECT_EQ(error_of([](std::size_t k) -> std::string {
                  if (k == 1) throw InputError("file1: damaged header");
                  return "ok";
              }),
              "file1: damaged header");
}

TEST(IsolatedCall, AChildThatAbortsNamesTheItemItWasOn) {
    const std::string e = error_of([](std::size_t k) -> std::string {
        if (k == 2) std::abort();
        return "ok";
    });
    EXPECT_EQ(e.rfind("file2: TestLib stopped on this file (signal 6", 0), 0u) << e;
}

TEST(IsolatedCall, AChildThatCrashesOrExitsIsAnError) {
    const std::string crash = error_of([](std::size_t) -> std::string {
        std::raise(SIGSEGV);
        return "ok";
    });
    EXPECT_EQ(crash.rfind("file0: TestLib stopped on this file (signal 11", 0), 0u) << crash;
    const std::string exited = error_of([](std::size_t k) -> std::string {
        if (k == 1) ::_exit(0);
        return "ok";
    });
    EXPECT_EQ(exited, "file1: TestLib ended without a result on this file");
}

TEST(IsolatedCall, AChildThatHangsIsKilledAtTheLimit) {
    const std::string e = error_of(
        [](std::size_t) -> std::string {
            for (;;) ::pause();
        },
        1, 0.5);
    EXPECT_EQ(e.rfind("file0: TestLib did not finish reading this file", 0), 0u) << e;
}

TEST(IsolatedCall, OtherFailuresAreNotInputErrors) {
    EXPECT_THROW(
        run_isolated(1, name, "TestLib", 10, [](std::size_t) -> std::string { throw std::bad_alloc(); }),
        std::bad_alloc);
    EXPECT_THROW(run_isolated(1, name, "TestLib", 10,
                              [](std::size_t) -> std::string { throw std::runtime_error("disk"); }),
                 warpcubes::RuntimeError);
}

// A small JSON parser for the readers (glTF's JSON chunk): a tree of values with bounded depth.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace warpcubes::detail {

struct JsonValue {
    enum class Kind : std::uint8_t { null, boolean, number, string, array, object };
    Kind kind = Kind::null;
    bool boolean = false;
    double number = 0.0;
    std::string string;
    std::vector<JsonValue> items;                           // arrays
    // Objects, in file order: member k is member_names[k] with value member_values[k]. (Two vectors,
    // not one of pairs: a pair needs JsonValue complete where a vector of it does not.)
    std::vector<std::string> member_names;
    std::vector<JsonValue> member_values;

    bool is_object() const { return kind == Kind::object; }
    bool is_array() const { return kind == Kind::array; }
    bool is_number() const { return kind == Kind::number; }
    /// The member named `key` of an object, or nullptr (also for non-objects).
    const JsonValue* find(std::string_view key) const;
};

/// Parses `text` as one JSON value (surrounding whitespace allowed). Throws InputError
/// ("PREFIX: invalid json: ...") on a syntax error or nesting deeper than 64 levels.
JsonValue parse_json(const std::string& prefix, std::string_view text);

} // namespace warpcubes::detail

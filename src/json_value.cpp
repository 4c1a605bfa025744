// A small recursive-descent JSON parser (RFC 8259), depth-limited.
#include "json_value.hpp"

#include <charconv>
#include <cmath>

#include "file_util.hpp"

namespace warpcubes::detail {

const JsonValue* JsonValue::find(std::string_view key) const {
    if (kind != Kind::object) return nullptr;
    for (std::size_t k = 0; k < member_names.size(); ++k)
        if (member_names[k] == key) return &member_values[k];
    return nullptr;
}

namespace {

constexpr int max_depth = 64;

class JsonParser {
public:
    JsonParser(const std::string& prefix, std::string_view text)
        : prefix_(prefix), p_(text.data()), end_(text.data() + text.size()) {}

    JsonValue document() {
        JsonValue v = value(0);
        skip_space();
        if (p_ != end_) fail("trailing characters after the value");
        return v;
    }

private:
    [[noreturn]] void fail(const std::string& what) { throw_input_error(prefix_, "invalid json: " + what); }

    void skip_space() {
        while (p_ < end_ && (*p_ == ' ' || *p_ == '\t' || *p_ == '\n' || *p_ == '\r')) ++p_;
    }
    bool literal(std::string_view word) {
        if (static_cast<std::size_t>(end_ - p_) < word.size() || std::string_view(p_, word.size()) != word)
            return false;
        p_ += word.size();
        return true;
    }

    JsonValue value(int depth) {
        if (depth > max_depth) fail("nested too deeply");
        skip_space();
        if (p_ >= end_) fail("unexpected end");
        JsonValue v;
        const char c = *p_;
        if (c == '{') {
            v.kind = JsonValue::Kind::object;
            ++p_;
            skip_space();
            if (p_ < end_ && *p_ == '}') {
                ++p_;
                return v;
            }
            for (;;) {
                skip_space();
                if (p_ >= end_ || *p_ != '"') fail("expected a member name");
                std::string name = string();
                skip_space();
                if (p_ >= end_ || *p_ != ':') fail("expected ':'");
                ++p_;
                JsonValue member = value(depth + 1);
                v.member_names.push_back(std::move(name));
                v.member_values.push_back(std::move(member));
                skip_space();
                if (p_ < end_ && *p_ == ',') {
                    ++p_;
                } else if (p_ < end_ && *p_ == '}') {
                    ++p_;
                    return v;
                } else {
                    fail("expected ',' or '}'");
                }
            }
        }
        if (c == '[') {
            v.kind = JsonValue::Kind::array;
            ++p_;
            skip_space();
            if (p_ < end_ && *p_ == ']') {
                ++p_;
                return v;
            }
            for (;;) {
                v.items.push_back(value(depth + 1));
                skip_space();
                if (p_ < end_ && *p_ == ',') {
                    ++p_;
                } else if (p_ < end_ && *p_ == ']') {
                    ++p_;
                    return v;
                } else {
                    fail("expected ',' or ']'");
                }
            }
        }
        if (c == '"') {
            v.kind = JsonValue::Kind::string;
            v.string = string();
            return v;
        }
        if (literal("true")) {
            v.kind = JsonValue::Kind::boolean;
            v.boolean = true;
            return v;
        }
        if (literal("false")) {
            v.kind = JsonValue::Kind::boolean;
            return v;
        }
        if (literal("null")) return v;
        if (c == '-' || (c >= '0' && c <= '9')) {
            v.kind = JsonValue::Kind::number;
            const auto r = std::from_chars(p_, end_, v.number);
            if (r.ec != std::errc() || !std::isfinite(v.number)) fail("invalid number");
            p_ = r.ptr;
            return v;
        }
        fail("unexpected character");
    }

    static void append_utf8(std::string& out, std::uint32_t cp) {
        if (cp < 0x80) {
            out += static_cast<char>(cp);
        } else if (cp < 0x800) {
            out += static_cast<char>(0xC0 | (cp >> 6));
            out += static_cast<char>(0x80 | (cp & 0x3F));
        } else if (cp < 0x10000) {
            out += static_cast<char>(0xE0 | (cp >> 12));
            out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
            out += static_cast<char>(0x80 | (cp & 0x3F));
        } else {
            out += static_cast<char>(0xF0 | (cp >> 18));
            out += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
            out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
            out += static_cast<char>(0x80 | (cp & 0x3F));
        }
    }

    std::uint32_t hex4() {
        if (end_ - p_ < 4) fail("truncated \\u escape");
        std::uint32_t cp = 0;
        for (int i = 0; i < 4; ++i) {
            const char h = *p_++;
            cp <<= 4;
            if (h >= '0' && h <= '9')
                cp |= static_cast<std::uint32_t>(h - '0');
            else if (h >= 'a' && h <= 'f')
                cp |= static_cast<std::uint32_t>(h - 'a' + 10);
            else if (h >= 'A' && h <= 'F')
                cp |= static_cast<std::uint32_t>(h - 'A' + 10);
            else
                fail("invalid \\u escape");
        }
        return cp;
    }

    std::string string() {
        ++p_; // opening quote
        std::string out;
        while (p_ < end_ && *p_ != '"') {
            const char c = *p_++;
            if (static_cast<unsigned char>(c) < 0x20) fail("control character in a string");
            if (c != '\\') {
                out += c;
                continue;
            }
            if (p_ >= end_) break;
            const char e = *p_++;
            switch (e) {
            case '"':
            case '\\':
            case '/':
                out += e;
                break;
            case 'b':
                out += '\b';
                break;
            case 'f':
                out += '\f';
                break;
            case 'n':
                out += '\n';
                break;
            case 'r':
                out += '\r';
                break;
            case 't':
                out += '\t';
                break;
            case 'u': {
                std::uint32_t cp = hex4();
                if (cp >= 0xD800 && cp < 0xDC00 && end_ - p_ >= 6 && p_[0] == '\\' && p_[1] == 'u') {
                    p_ += 2;
                    const std::uint32_t low = hex4();
                    if (low < 0xDC00 || low >= 0xE000) fail("invalid surrogate pair");
                    cp = 0x10000 + ((cp - 0xD800) << 10) + (low - 0xDC00);
                }
                append_utf8(out, cp);
                break;
            }
            default:
                fail("invalid escape");
            }
        }
        if (p_ >= end_) fail("unterminated string");
        ++p_; // closing quote
        return out;
    }

    const std::string& prefix_;
    const char* p_;
    const char* end_;
};

} // namespace

JsonValue parse_json(const std::string& prefix, std::string_view text) {
    return JsonParser(prefix, text).document();
}

} // namespace warpcubes::detail

// The library's exceptions. Library code never exits: it throws, and the caller decides.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>

namespace pyroclast {

/// An input the user can fix: a scene file, an override, an option value.
class SceneError : public std::runtime_error {
  public:
    /// `source` names where the input came from (a file path or a `--set` option), line and
    /// column count from 1 (0 when unknown), `what` says what is wrong and what was expected.
    SceneError(std::string source, uint32_t line, uint32_t column, std::string message)
        : std::runtime_error(format(source, line, column, message)), source_(std::move(source)), line_(line),
          column_(column), message_(std::move(message)) {}

    const std::string &source() const { return source_; }
    uint32_t line() const { return line_; }
    uint32_t column() const { return column_; }
    /// The message without its location.
    const std::string &message() const { return message_; }

  private:
    static std::string format(const std::string &source, uint32_t line, uint32_t column, const std::string &message) {
        // Appended piece by piece: GCC 12 warns falsely (-Wrestrict) on where + ": " + message.
        std::string where = source;
        if (line > 0)
            where.append(":").append(std::to_string(line)).append(":").append(std::to_string(column));
        if (where.empty())
            return message;
        where.append(": ");
        where.append(message);
        return where;
    }

    std::string source_;
    uint32_t line_, column_;
    std::string message_;
};

/// An output the user can fix: a path that cannot be written, an extension or an option that
/// does not fit the output's format.
class OutputError : public std::runtime_error {
  public:
    using std::runtime_error::runtime_error;
};

/// An image file that could not be written or read.
class ImageError : public std::runtime_error {
  public:
    using std::runtime_error::runtime_error;
};

} // namespace pyroclast

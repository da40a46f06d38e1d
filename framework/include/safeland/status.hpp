#pragma once
#include <string>
#include <utility>

namespace safeland {

/// Result of a stage call. Stages return a Status instead of throwing; the runner also converts any
/// exception that escapes a plugin into an Error status naming the stage instance.
class Status {
 public:
  enum class Code { kOk, kEndOfStream, kInvalidInput, kError };

  Status() = default;
  static Status ok() { return {}; }
  static Status endOfStream() { return Status(Code::kEndOfStream, "end of stream"); }
  static Status invalidInput(std::string message) { return Status(Code::kInvalidInput, std::move(message)); }
  static Status error(std::string message) { return Status(Code::kError, std::move(message)); }

  bool isOk() const { return code_ == Code::kOk; }
  bool isEndOfStream() const { return code_ == Code::kEndOfStream; }
  Code code() const { return code_; }
  const std::string& message() const { return message_; }
  /// "ok", "end_of_stream", "invalid_input" or "error".
  const char* codeName() const;

 private:
  Status(Code code, std::string message) : code_(code), message_(std::move(message)) {}
  Code code_ = Code::kOk;
  std::string message_;
};

}  // namespace safeland

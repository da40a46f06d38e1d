#pragma once
#include <string>
#include <utility>

namespace safeland {

/// Result of a stage call. Stages return a Status instead of throwing; the runner also converts any
/// exception that escapes a plugin into an Error status naming the stage instance.
class Status {
 public:
  /// kNotReady: a live source has no new frame yet (a camera still opening, between frames, or
  /// being reopened). Not a failure and not the end: the runner runs no other stage, logs nothing,
  /// waits briefly and reads again (docs/writing-a-plugin.md, "Sources").
  enum class Code { kOk, kEndOfStream, kInvalidInput, kError, kNotReady };

  Status() = default;
  static Status ok() { return {}; }
  static Status endOfStream() { return Status(Code::kEndOfStream, "end of stream"); }
  static Status invalidInput(std::string message) { return Status(Code::kInvalidInput, std::move(message)); }
  static Status error(std::string message) { return Status(Code::kError, std::move(message)); }
  /// "No frame yet" from a live source; `message` says what it is waiting for.
  static Status notReady(std::string message) { return Status(Code::kNotReady, std::move(message)); }

  bool isOk() const { return code_ == Code::kOk; }
  bool isEndOfStream() const { return code_ == Code::kEndOfStream; }
  bool isNotReady() const { return code_ == Code::kNotReady; }
  Code code() const { return code_; }
  const std::string& message() const { return message_; }
  /// "ok", "end_of_stream", "invalid_input", "error" or "not_ready".
  const char* codeName() const;

 private:
  Status(Code code, std::string message) : code_(code), message_(std::move(message)) {}
  Code code_ = Code::kOk;
  std::string message_;
};

}  // namespace safeland

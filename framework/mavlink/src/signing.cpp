#include "safeland/mavlink/signing.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <openssl/evp.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <iterator>
#include <stdexcept>

namespace safeland::mavlink {

namespace {

// SHA-256 of the concatenation of `parts` (OpenSSL's EVP digest).
std::array<std::uint8_t, 32> sha256(std::initializer_list<std::pair<const std::uint8_t*, std::size_t>> parts) {
  std::array<std::uint8_t, 32> digest{};
  EVP_MD_CTX* ctx = EVP_MD_CTX_new();
  bool ok = ctx != nullptr && EVP_DigestInit_ex(ctx, EVP_sha256(), nullptr) == 1;
  for (const auto& [data, n] : parts) ok = ok && EVP_DigestUpdate(ctx, data, n) == 1;
  unsigned int length = 0;
  ok = ok && EVP_DigestFinal_ex(ctx, digest.data(), &length) == 1 && length == digest.size();
  EVP_MD_CTX_free(ctx);
  if (!ok) throw std::runtime_error("MAVLink signing: OpenSSL's SHA-256 failed");
  return digest;
}

int hexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

}  // namespace

SigningKey signingKeyFromPassphrase(std::string_view passphrase) {
  return sha256({{reinterpret_cast<const std::uint8_t*>(passphrase.data()), passphrase.size()}});
}

SigningKey readSigningKeyFile(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0)
    throw std::runtime_error("MAVLink signing key file '" + path + "': " + std::strerror(errno));
  if (!S_ISREG(st.st_mode))  // a FIFO would block the read, a device never end it
    throw std::runtime_error("MAVLink signing key file '" + path + "' is not a regular file; refused before reading");
  if ((st.st_mode & (S_IRWXG | S_IRWXO)) != 0)
    throw std::runtime_error("MAVLink signing key file '" + path +
                             "' is accessible by users other than its owner (a secret key: chmod 600 it)");
  std::ifstream in(path, std::ios::binary);
  std::string text;
  constexpr std::size_t kMaxRead = 4096;  // a key file is 64 digits; never read a huge file whole
  text.resize(kMaxRead + 1);
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  if (in.bad()) throw std::runtime_error("MAVLink signing key file '" + path + "' cannot be read");
  text.resize(static_cast<std::size_t>(in.gcount()));
  const auto not_space = [](unsigned char c) { return !std::isspace(c); };
  const auto first = std::find_if(text.begin(), text.end(), not_space);
  const auto last = std::find_if(text.rbegin(), text.rend(), not_space).base();
  const std::string digits = first < last ? std::string(first, last) : std::string();
  SigningKey key{};
  bool ok = digits.size() == 2 * key.size();
  for (std::size_t i = 0; ok && i < key.size(); ++i) {
    const int hi = hexValue(digits[2 * i]), lo = hexValue(digits[2 * i + 1]);
    ok = hi >= 0 && lo >= 0;
    key[i] = static_cast<std::uint8_t>(ok ? hi * 16 + lo : 0);
  }
  if (!ok)
    throw std::runtime_error("MAVLink signing key file '" + path +
                             "' must hold exactly 64 hexadecimal digits (the 32-byte key; "
                             "printf %s PASSPHRASE | sha256sum | cut -c1-64 makes one)");
  return key;
}

std::optional<SigningOptions> signingOptions(const std::string& key_file, int link_id, bool accept_unsigned) {
  if (key_file.empty()) return std::nullopt;
  return SigningOptions{readSigningKeyFile(key_file), static_cast<std::uint8_t>(link_id), accept_unsigned};
}

std::optional<std::uint64_t> readSigningTimestampFile(const std::string& path) {
  const std::string what = "MAVLink signing timestamp file '" + path + "'";
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode))
    throw std::runtime_error(what + " is not a regular file; refused before reading");
  std::ifstream in(path);
  if (!in) {
    if (errno == ENOENT) return std::nullopt;  // the first run
    throw std::runtime_error(what + ": " + std::strerror(errno));
  }
  std::string text;
  text.resize(64);  // a 48-bit number has 15 digits; never read a huge file whole
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  if (in.bad()) throw std::runtime_error(what + " cannot be read");
  text.resize(static_cast<std::size_t>(in.gcount()));
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back()))) text.pop_back();
  constexpr std::uint64_t kMax48 = (std::uint64_t{1} << 48) - 1;
  std::uint64_t value = 0;
  bool ok = !text.empty() && text.size() <= 15;
  for (const char c : text) {
    ok = ok && c >= '0' && c <= '9';
    if (ok) value = value * 10 + static_cast<std::uint64_t>(c - '0');
  }
  if (!ok || value > kMax48)
    throw std::runtime_error(what + " must hold one decimal number, the last signing timestamp (10 us units since 2015), "
                             "at most 2^48 - 1; delete it to start from the clock");
  return value;
}

void writeSigningTimestampFile(const std::string& path, std::uint64_t timestamp) {
  const std::string what = "MAVLink signing timestamp file '" + path + "'";
  const std::string temporary = path + ".tmp";
  const int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  if (fd < 0) throw std::runtime_error(what + ": cannot create '" + temporary + "': " + std::strerror(errno));
  const std::string text = std::to_string(timestamp) + "\n";
  const bool written = ::write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size()) && ::fsync(fd) == 0;
  const int error = errno;
  ::close(fd);
  if (!written || ::rename(temporary.c_str(), path.c_str()) != 0) {
    const std::string reason = std::strerror(written ? errno : error);
    ::unlink(temporary.c_str());
    throw std::runtime_error(what + ": not written: " + reason);
  }
}

std::uint64_t signingTimestamp(std::chrono::system_clock::time_point t) {
  constexpr std::int64_t kEpoch2015UnixS = 1420070400;  // 2015-01-01 00:00:00 UTC
  const std::int64_t us = std::chrono::duration_cast<std::chrono::microseconds>(t.time_since_epoch()).count();
  const std::int64_t since = us / 10 - kEpoch2015UnixS * static_cast<std::int64_t>(kSigningTicksPerSecond);
  return since > 0 ? static_cast<std::uint64_t>(since) : 0;
}

std::array<std::uint8_t, 6> frameSignature(const SigningKey& key, const std::uint8_t* frame, std::size_t length) {
  const auto digest = sha256({{key.data(), key.size()}, {frame, length}});
  std::array<std::uint8_t, 6> out{};
  std::copy_n(digest.begin(), out.size(), out.begin());
  return out;
}

std::optional<VerifiedSignature> verifySignedFrame(const SigningKey& key, const std::uint8_t* frame, std::size_t length) {
  constexpr std::size_t kSignatureBlock = 13;  // link id (1), timestamp (6), signature (6): codec.hpp's kSignatureLength
  if (frame == nullptr || length < kSignatureBlock) return std::nullopt;
  const std::uint8_t* block = frame + length - kSignatureBlock;
  const auto expected = frameSignature(key, frame, length - 6);
  if (!std::equal(expected.begin(), expected.end(), block + 7)) return std::nullopt;
  VerifiedSignature v;
  v.link_id = block[0];
  for (int i = 5; i >= 0; --i) v.timestamp = (v.timestamp << 8) | block[1 + i];  // little-endian
  return v;
}

std::vector<std::uint8_t> Signer::encode(const Message& message, std::uint8_t seq, std::uint8_t sysid,
                                         std::uint8_t compid, std::chrono::system_clock::time_point now) {
  last_timestamp_ = std::max(signingTimestamp(now), last_timestamp_ + 1);
  return encodeSigned(message, seq, sysid, compid, options_, last_timestamp_);
}

bool SignatureReplayGuard::accept(std::uint8_t sysid, std::uint8_t compid, std::uint8_t link_id,
                                  std::uint64_t timestamp, std::chrono::system_clock::time_point now) {
  local_ = std::max(local_, signingTimestamp(now));
  const auto stream = std::make_tuple(sysid, compid, link_id);
  const auto it = last_.find(stream);
  if (it != last_.end()) {
    if (timestamp <= it->second) return false;  // a replay, or out of order
  } else if (timestamp + kNewStreamWindow < local_ || timestamp <= stored_floor_) {
    return false;  // a new stream's first frame more than a minute old, or from before the restart: played back
  }
  last_[stream] = timestamp;
  local_ = std::max(local_, timestamp);
  return true;
}

}  // namespace safeland::mavlink

#include "safeland/mavlink/messages.hpp"

#include <algorithm>
#include <cstring>
#include <type_traits>
#include <utility>

#include "safeland/mavlink/crc.hpp"

namespace safeland::mavlink {

namespace {

template <std::size_t N>
struct UnsignedOf;
template <>
struct UnsignedOf<1> { using type = std::uint8_t; };
template <>
struct UnsignedOf<2> { using type = std::uint16_t; };
template <>
struct UnsignedOf<4> { using type = std::uint32_t; };
template <>
struct UnsignedOf<8> { using type = std::uint64_t; };

// Little-endian whatever the host: a field's bytes are copied into an unsigned integer of its
// size (memcpy, so floats keep their IEEE-754 bits), which is then written byte by byte.
template <class T>
void storeLe(const T& value, std::uint8_t* out) {
  using U = typename UnsignedOf<sizeof(T)>::type;
  U bits;
  std::memcpy(&bits, &value, sizeof(T));
  for (std::size_t i = 0; i < sizeof(T); ++i) out[i] = static_cast<std::uint8_t>(bits >> (8 * i));
}

template <class T>
T loadLe(const std::uint8_t* in) {
  using U = typename UnsignedOf<sizeof(T)>::type;
  U bits = 0;
  for (std::size_t i = 0; i < sizeof(T); ++i) bits = static_cast<U>(bits | (static_cast<U>(in[i]) << (8 * i)));
  T value;
  std::memcpy(&value, &bits, sizeof(T));
  return value;
}

struct Writer {
  std::uint8_t* out;
  std::size_t pos = 0;
  template <class T>
  void operator()(const char*, const T& value) {
    static_assert(std::is_arithmetic_v<T>);
    storeLe(value, out + pos);
    pos += sizeof(T);
  }
  template <class T, std::size_t N>
  void operator()(const char* name, const std::array<T, N>& values) {
    for (const T& v : values) (*this)(name, v);
  }
};

struct Reader {
  const std::uint8_t* in;
  std::size_t pos = 0;
  template <class T>
  void operator()(const char*, T& value) {
    static_assert(std::is_arithmetic_v<T>);
    value = loadLe<T>(in + pos);
    pos += sizeof(T);
  }
  template <class T, std::size_t N>
  void operator()(const char* name, std::array<T, N>& values) {
    for (T& v : values) (*this)(name, v);
  }
};

template <class M>
void decodeInto(const std::uint8_t* in, Message& out) {
  out = decodePayload<M>(in);
}

struct Registry {
  std::vector<MessageInfo> infos;
  std::vector<void (*)(const std::uint8_t*, Message&)> decoders;
};

template <std::size_t... I>
Registry makeRegistry(std::index_sequence<I...>) {
  Registry r;
  (r.infos.push_back({std::variant_alternative_t<I, Message>::kId, std::variant_alternative_t<I, Message>::kName,
                      std::variant_alternative_t<I, Message>::kCrcExtra,
                      std::variant_alternative_t<I, Message>::kMinLength,
                      std::variant_alternative_t<I, Message>::kMaxLength,
                      std::variant_alternative_t<I, Message>::kFields.data(),
                      std::variant_alternative_t<I, Message>::kFields.size()}),
   ...);
  (r.decoders.push_back(&decodeInto<std::variant_alternative_t<I, Message>>), ...);
  return r;
}

const Registry& registry() {
  static const Registry r = makeRegistry(std::make_index_sequence<std::variant_size_v<Message>>{});
  return r;
}

}  // namespace

std::size_t fieldTypeSize(std::string_view type) {
  if (type == "uint8_t" || type == "int8_t" || type == "char" || type == "uint8_t_mavlink_version") return 1;
  if (type == "uint16_t" || type == "int16_t") return 2;
  if (type == "uint32_t" || type == "int32_t" || type == "float") return 4;
  if (type == "uint64_t" || type == "int64_t" || type == "double") return 8;
  return 0;
}

std::vector<WireField> wireLayout(const FieldInfo* fields, std::size_t count) {
  std::vector<const FieldInfo*> base;
  std::vector<const FieldInfo*> extensions;
  for (std::size_t i = 0; i < count; ++i) (fields[i].extension ? extensions : base).push_back(&fields[i]);
  std::stable_sort(base.begin(), base.end(), [](const FieldInfo* a, const FieldInfo* b) {
    return fieldTypeSize(a->type) > fieldTypeSize(b->type);
  });
  std::vector<WireField> layout;
  std::size_t offset = 0;
  for (const auto* list : {&base, &extensions}) {
    for (const FieldInfo* f : *list) {
      const std::size_t size = fieldTypeSize(f->type) * (f->array_length ? f->array_length : 1);
      layout.push_back({f, offset, size});
      offset += size;
    }
  }
  return layout;
}

std::uint8_t computeCrcExtra(std::string_view name, const FieldInfo* fields, std::size_t count) {
  std::uint16_t crc = kCrcInit;
  const auto add = [&crc](std::string_view text) {
    for (char c : text) crc = crcAccumulate(static_cast<std::uint8_t>(c), crc);
  };
  add(name);
  add(" ");
  for (const WireField& w : wireLayout(fields, count)) {
    if (w.field->extension) continue;
    const std::string_view type = w.field->type;
    add(type == "uint8_t_mavlink_version" ? std::string_view("uint8_t") : type);
    add(" ");
    add(w.field->name);
    add(" ");
    if (w.field->array_length) crc = crcAccumulate(w.field->array_length, crc);
  }
  return static_cast<std::uint8_t>((crc & 0xFF) ^ (crc >> 8));
}

template <class M>
std::size_t encodePayload(const M& message, std::uint8_t* out) {
  Writer w{out};
  M::wire(message, w);
  return w.pos;
}

template <class M>
M decodePayload(const std::uint8_t* in) {
  M message;
  Reader r{in};
  M::wire(message, r);
  return message;
}

#define SAFELAND_MAVLINK_INSTANTIATE(M)                                  \
  template std::size_t encodePayload<M>(const M&, std::uint8_t*); \
  template M decodePayload<M>(const std::uint8_t*);
SAFELAND_MAVLINK_INSTANTIATE(Heartbeat)
SAFELAND_MAVLINK_INSTANTIATE(Attitude)
SAFELAND_MAVLINK_INSTANTIATE(LocalPositionNed)
SAFELAND_MAVLINK_INSTANTIATE(GlobalPositionInt)
SAFELAND_MAVLINK_INSTANTIATE(DistanceSensor)
SAFELAND_MAVLINK_INSTANTIATE(Altitude)
SAFELAND_MAVLINK_INSTANTIATE(ExtendedSysState)
SAFELAND_MAVLINK_INSTANTIATE(LandingTarget)
SAFELAND_MAVLINK_INSTANTIATE(SetPositionTargetLocalNed)
SAFELAND_MAVLINK_INSTANTIATE(CommandLong)
SAFELAND_MAVLINK_INSTANTIATE(CommandAck)
SAFELAND_MAVLINK_INSTANTIATE(Timesync)
SAFELAND_MAVLINK_INSTANTIATE(StatusText)
SAFELAND_MAVLINK_INSTANTIATE(SetupSigning)
#undef SAFELAND_MAVLINK_INSTANTIATE

const std::vector<MessageInfo>& knownMessages() { return registry().infos; }

const MessageInfo* findMessage(std::uint32_t id) {
  for (const MessageInfo& info : registry().infos) {
    if (info.id == id) return &info;
  }
  return nullptr;
}

bool decodeMessage(std::uint32_t id, const std::uint8_t* in, Message& out) {
  const Registry& r = registry();
  for (std::size_t i = 0; i < r.infos.size(); ++i) {
    if (r.infos[i].id == id) {
      r.decoders[i](in, out);
      return true;
    }
  }
  return false;
}

std::uint32_t messageId(const Message& message) {
  return std::visit([](const auto& m) { return std::decay_t<decltype(m)>::kId; }, message);
}

const char* messageName(const Message& message) {
  return std::visit([](const auto& m) { return std::decay_t<decltype(m)>::kName; }, message);
}

}  // namespace safeland::mavlink

'use strict'
// Shared by decode.js and encode.js: node-mavlink's message classes by id and by XML name, and
// the JSON form both scripts use: fields by their XML (snake_case) names; 64-bit integers as
// decimal strings; floats as numbers, non-finite ones as the strings "NaN", "Infinity",
// "-Infinity"; char arrays as strings; other arrays as arrays.
const mavlink = require('node-mavlink')

const REGISTRY = { ...mavlink.minimal.REGISTRY, ...mavlink.common.REGISTRY }
const BY_NAME = {}
for (const clazz of Object.values(REGISTRY)) BY_NAME[clazz.MSG_NAME] = clazz

function toJsonValue(value) {
  if (typeof value === 'bigint') return value.toString()
  if (typeof value === 'number' && !Number.isFinite(value)) return String(value)
  if (Array.isArray(value)) return value.map(toJsonValue)
  return value
}

function fromJsonValue(value, field) {
  const base = field.type.replace('[]', '')
  const convert = v => {
    if (base === 'int64_t' || base === 'uint64_t') return BigInt(v)
    if (typeof v === 'string' && (base === 'float' || base === 'double')) return Number(v)
    return v
  }
  if (field.type.endsWith('[]') && base !== 'char') return value.map(convert)
  return convert(value)
}

// One decoded packet in the form decode.js and listen.js print:
//   {"msgid","name","version","seq","sysid","compid","payload_length","fields":{...}}
function packetJson(packet) {
  const h = packet.header
  const clazz = REGISTRY[h.msgid]
  const out = {
    msgid: h.msgid,
    name: clazz ? clazz.MSG_NAME : null,
    version: h.magic === 0xFD ? 2 : 1,
    seq: h.seq,
    sysid: h.sysid,
    compid: h.compid,
    payload_length: h.payloadLength,
    fields: {},
  }
  if (clazz) {
    const data = packet.protocol.data(packet.payload, clazz)
    for (const field of clazz.FIELDS) out.fields[field.source] = toJsonValue(data[field.name])
  }
  return out
}

// A message of the encode.js JSON form ({"name","sysid","compid","fields"}) as a MAVLink 2 frame
// (with IFLAG_SIGNED in `incompatibilityFlags` for a frame to be signed next).
function encodeJson(m, seq, incompatibilityFlags = 0) {
  const clazz = BY_NAME[m.name]
  if (!clazz) throw new Error(`unknown message ${m.name}`)
  const data = new clazz()
  for (const [source, value] of Object.entries(m.fields || {})) {
    const field = clazz.FIELDS.find(f => f.source === source)
    if (!field) throw new Error(`${m.name} has no field ${source}`)
    data[field.name] = fromJsonValue(value, field)
  }
  const protocol = new mavlink.MavLinkProtocolV2(m.sysid ?? 1, m.compid ?? 1, incompatibilityFlags)
  return protocol.serialize(data, seq & 0xFF)
}

module.exports = { mavlink, REGISTRY, BY_NAME, toJsonValue, fromJsonValue, packetJson, encodeJson }

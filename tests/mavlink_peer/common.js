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

module.exports = { mavlink, REGISTRY, BY_NAME, toJsonValue, fromJsonValue }

#!/usr/bin/env node
'use strict'
// Encodes messages with node-mavlink into raw MAVLink 2 frames.
// Input (JSON file, "-" for stdin): an array of
//   {"name":"LANDING_TARGET","sysid":1,"compid":1,"seq":0,"fields":{"<xml field name>":value,...}}
// (sysid/compid/seq optional: 1, 1, position in the array; fields not given stay 0).
// Output: `encode.js IN OUT` writes the frames, concatenated, to OUT ("-" for stdout).
// `encode.js --key HEX --link-id N --timestamp-ms T IN OUT` signs them with node-mavlink
// (frame i at T + i ms, so every frame of a stream is newer than the one before).
const fs = require('node:fs')
const { mavlink, BY_NAME, fromJsonValue } = require('./common')

const args = process.argv.slice(2)
const option = name => {
  const at = args.indexOf(name)
  if (at < 0) return null
  const value = args[at + 1]
  args.splice(at, 2)
  return value
}
const keyHex = option('--key')
const linkId = Number(option('--link-id') ?? 0)
const timestampMs = Number(option('--timestamp-ms') ?? Date.now())
const [inFile, outFile] = args
if (!inFile || !outFile || (keyHex && Buffer.from(keyHex, 'hex').length !== 32)) {
  process.stderr.write('usage: encode.js [--key HEX --link-id N --timestamp-ms T] IN.json OUT.bin\n')
  process.exit(2)
}
const messages = JSON.parse(fs.readFileSync(inFile === '-' ? 0 : inFile, 'utf8'))
const frames = messages.map((m, index) => {
  const clazz = BY_NAME[m.name]
  if (!clazz) throw new Error(`encode.js: unknown message ${m.name}`)
  const data = new clazz()
  for (const [source, value] of Object.entries(m.fields || {})) {
    const field = clazz.FIELDS.find(f => f.source === source)
    if (!field) throw new Error(`encode.js: ${m.name} has no field ${source}`)
    data[field.name] = fromJsonValue(value, field)
  }
  if (!keyHex) {
    const protocol = new mavlink.MavLinkProtocolV2(m.sysid ?? 1, m.compid ?? 1)
    return protocol.serialize(data, (m.seq ?? index) & 0xFF)
  }
  const protocol = new mavlink.MavLinkProtocolV2(m.sysid ?? 1, m.compid ?? 1, mavlink.MavLinkProtocolV2.IFLAG_SIGNED)
  const frame = protocol.serialize(data, (m.seq ?? index) & 0xFF)
  return protocol.sign(frame, linkId, Buffer.from(keyHex, 'hex'), timestampMs + index)
})
const out = Buffer.concat(frames)
if (outFile === '-') process.stdout.write(out)
else fs.writeFileSync(outFile, out)

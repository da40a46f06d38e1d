#!/usr/bin/env node
'use strict'
// Encodes messages with node-mavlink into raw MAVLink 2 frames.
// Input (JSON file, "-" for stdin): an array of
//   {"name":"LANDING_TARGET","sysid":1,"compid":1,"seq":0,"fields":{"<xml field name>":value,...}}
// (sysid/compid/seq optional: 1, 1, position in the array; fields not given stay 0).
// Output: `encode.js IN OUT` writes the frames, concatenated, to OUT ("-" for stdout).
const fs = require('node:fs')
const { mavlink, BY_NAME, fromJsonValue } = require('./common')

const [inFile, outFile] = process.argv.slice(2)
if (!inFile || !outFile) {
  process.stderr.write('usage: encode.js IN.json OUT.bin\n')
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
  const protocol = new mavlink.MavLinkProtocolV2(m.sysid ?? 1, m.compid ?? 1)
  return protocol.serialize(data, (m.seq ?? index) & 0xFF)
})
const out = Buffer.concat(frames)
if (outFile === '-') process.stdout.write(out)
else fs.writeFileSync(outFile, out)

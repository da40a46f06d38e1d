#!/usr/bin/env node
'use strict'
// Writes a MAVLink telemetry log (.tlog, as QGroundControl and MAVProxy write it) with node-mavlink:
// each record an 8-byte big-endian timestamp (microseconds since the UNIX epoch) followed by one
// MAVLink 2 frame.
//   tlog.js SCRIPT.json OUT.tlog
// SCRIPT: an array of {"t_us": "<decimal string>", "name": ..., "sysid", "compid", "fields": {...}}
// in encode.js's form, written in the array's order, one sequence counter per (sysid, compid).
const fs = require('node:fs')
const { encodeJson } = require('./common')

const [inFile, outFile] = process.argv.slice(2)
if (!inFile || !outFile) {
  process.stderr.write('usage: tlog.js SCRIPT.json OUT.tlog\n')
  process.exit(2)
}
const script = JSON.parse(fs.readFileSync(inFile === '-' ? 0 : inFile, 'utf8'))
const sequences = new Map()
const records = script.map(m => {
  const key = `${m.sysid ?? 1}/${m.compid ?? 1}`
  const seq = sequences.get(key) ?? 0
  sequences.set(key, seq + 1)
  const stamp = Buffer.alloc(8)
  stamp.writeBigUInt64BE(BigInt(m.t_us))
  return Buffer.concat([stamp, encodeJson(m, seq)])
})
fs.writeFileSync(outFile, Buffer.concat(records))
process.stdout.write(JSON.stringify({ records: records.length }) + '\n')

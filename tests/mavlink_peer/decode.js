#!/usr/bin/env node
'use strict'
// Decodes MAVLink frames with node-mavlink and prints one JSON object per message:
//   {"msgid":..,"name":..,"version":1|2,"seq":..,"sysid":..,"compid":..,"payload_length":..,
//    "fields":{"<xml field name>":value,...}}
// Input: `decode.js FILE` (hex text: whitespace ignored, one or many frames) or
//        `decode.js --raw FILE` (raw bytes); FILE "-" is stdin.
// `--key HEX` (64 hex digits, before FILE): signed frames also print
//   "signature":{"link_id":..,"timestamp":..,"matches":true|false}, checked by node-mavlink.
// Frames node-mavlink rejects (bad CRC) are not printed; their count goes to stderr at the end.
const fs = require('node:fs')
const { Readable } = require('node:stream')
const { mavlink, packetJson } = require('./common')

const args = process.argv.slice(2)
let key = null
if (args[0] === '--key') {
  key = Buffer.from(args[1], 'hex')
  args.splice(0, 2)
}
const raw = args[0] === '--raw'
const file = raw ? args[1] : args[0]
if (!file || (key && key.length !== 32)) {
  process.stderr.write('usage: decode.js [--key HEX] [--raw] FILE\n')
  process.exit(2)
}
const input = fs.readFileSync(file === '-' ? 0 : file)
const bytes = raw ? input : Buffer.from(input.toString('latin1').replace(/\s+/g, ''), 'hex')

let crcErrors = 0
const stream = mavlink.createMavLinkStream(Readable.from([bytes]), { onCrcError: () => { crcErrors++ } })
stream.on('data', packet => {
  const out = packetJson(packet)
  if (key && packet.signature) {
    out.signature = { link_id: packet.signature.linkId, timestamp: packet.signature.timestamp, matches: packet.signature.matches(key) }
  }
  process.stdout.write(JSON.stringify(out) + '\n')
})
stream.on('end', () => {
  if (crcErrors) process.stderr.write(`decode.js: ${crcErrors} frame(s) with a bad CRC\n`)
})

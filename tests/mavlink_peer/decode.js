#!/usr/bin/env node
'use strict'
// Decodes MAVLink frames with node-mavlink and prints one JSON object per message:
//   {"msgid":..,"name":..,"version":1|2,"seq":..,"sysid":..,"compid":..,"payload_length":..,
//    "fields":{"<xml field name>":value,...}}
// Input: `decode.js FILE` (hex text: whitespace ignored, one or many frames) or
//        `decode.js --raw FILE` (raw bytes); FILE "-" is stdin.
// Frames node-mavlink rejects (bad CRC) are not printed; their count goes to stderr at the end.
const fs = require('node:fs')
const { Readable } = require('node:stream')
const { mavlink, packetJson } = require('./common')

const args = process.argv.slice(2)
const raw = args[0] === '--raw'
const file = raw ? args[1] : args[0]
if (!file) {
  process.stderr.write('usage: decode.js [--raw] FILE\n')
  process.exit(2)
}
const input = fs.readFileSync(file === '-' ? 0 : file)
const bytes = raw ? input : Buffer.from(input.toString('latin1').replace(/\s+/g, ''), 'hex')

let crcErrors = 0
const stream = mavlink.createMavLinkStream(Readable.from([bytes]), { onCrcError: () => { crcErrors++ } })
stream.on('data', packet => {
  process.stdout.write(JSON.stringify(packetJson(packet)) + '\n')
})
stream.on('end', () => {
  if (crcErrors) process.stderr.write(`decode.js: ${crcErrors} frame(s) with a bad CRC\n`)
})

#!/usr/bin/env node
'use strict'
// Sends scripted telemetry with node-mavlink over UDP, each message at its own time.
//   send.js --port N [--host 127.0.0.1] SCRIPT.json       ("-" reads the script from stdin)
// SCRIPT: an array of {"at_ms": T, "name": "LOCAL_POSITION_NED", "sysid": 1, "compid": 1,
// "fields": {...}} in encode.js's form (fields by their XML names), sent T ms after the start, one
// datagram per message, in the array's order for equal times, with one sequence counter per
// (sysid, compid). Prints {"started": true} when it starts and {"sent": COUNT} when done.
const fs = require('node:fs')
const dgram = require('node:dgram')
const { encodeJson } = require('./common')

const args = process.argv.slice(2)
let port = 0
let host = '127.0.0.1'
let file = null
for (let i = 0; i < args.length; ++i) {
  if (args[i] === '--port') port = Number(args[++i])
  else if (args[i] === '--host') host = args[++i]
  else file = args[i]
}
if (!port || !file) {
  process.stderr.write('usage: send.js --port N [--host H] SCRIPT.json\n')
  process.exit(2)
}
const script = JSON.parse(fs.readFileSync(file === '-' ? 0 : file, 'utf8'))
  .map((m, index) => ({ ...m, index }))
  .sort((a, b) => (a.at_ms ?? 0) - (b.at_ms ?? 0) || a.index - b.index)
const sequences = new Map()
const socket = dgram.createSocket('udp4')
const start = Date.now()
let sent = 0
process.stdout.write(JSON.stringify({ started: true }) + '\n')

function next(i) {
  if (i >= script.length) {
    socket.close(() => process.stdout.write(JSON.stringify({ sent }) + '\n'))
    return
  }
  const m = script[i]
  const wait = start + (m.at_ms ?? 0) - Date.now()
  if (wait > 0) {
    setTimeout(() => next(i), wait)
    return
  }
  const key = `${m.sysid ?? 1}/${m.compid ?? 1}`
  const seq = sequences.get(key) ?? 0
  sequences.set(key, seq + 1)
  socket.send(encodeJson(m, seq), port, host, error => {
    if (error) {
      process.stderr.write(`send.js: ${error.message}\n`)
      process.exit(1)
    }
    ++sent
    next(i + 1)
  })
}
next(0)

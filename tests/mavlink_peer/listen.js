#!/usr/bin/env node
'use strict'
// A UDP MAVLink peer for tests: binds 127.0.0.1 (port 0 = any free one), prints
//   {"listening":PORT}
// then one JSON line per message node-mavlink decodes (decode.js's form plus "t_ms", the arrival
// time in ms since listen.js started), until stdin closes or SIGTERM/SIGINT.
// `--reply FILE` (encode.js's JSON form): those messages are sent, as MAVLink 2 frames, to each
// new sender when its first datagram arrives (e.g. a HEARTBEAT and LOCAL_POSITION_NED of a
// pretend autopilot), and again every `--reply-every MS` milliseconds if given.
// `--key HEX` (64 hex digits): the replies are signed with that key (link id 0), and each signed
// message printed carries "signature":{"link_id","timestamp","matches"} as node-mavlink checks it.
// Like an autopilot using the MAVLink C library (the specification's timestamp rule), the replies
// are then signed above the newest timestamp of a correctly signed frame received.
// Frames node-mavlink rejects (bad CRC) are counted: {"crc_errors":N} is printed at the end.
const dgram = require('node:dgram')
const fs = require('node:fs')
const { PassThrough } = require('node:stream')
const { mavlink, packetJson, encodeJson } = require('./common')

const args = process.argv.slice(2)
let port = 0
let replies = []
let replyEvery = 0
let key = null
let lastSignedMs = 0  // the newest signing time used or adopted, ms since 1970
for (let i = 0; i < args.length; i++) {
  if (args[i] === '--port') port = Number(args[++i])
  else if (args[i] === '--reply') replies = JSON.parse(fs.readFileSync(args[++i], 'utf8'))
  else if (args[i] === '--reply-every') replyEvery = Number(args[++i])
  else if (args[i] === '--key') key = Buffer.from(args[++i], 'hex')
  else {
    process.stderr.write('usage: listen.js [--port N] [--reply FILE.json] [--reply-every MS] [--key HEX]\n')
    process.exit(2)
  }
}

const started = Date.now()
let crcErrors = 0
let replySeq = 0
const peers = new Map()
const input = new PassThrough()
const stream = mavlink.createMavLinkStream(input, { onCrcError: () => { crcErrors++ } })
stream.on('data', packet => {
  const out = packetJson(packet)
  out.t_ms = Date.now() - started
  if (key && packet.signature) {
    out.signature = { link_id: packet.signature.linkId, timestamp: packet.signature.timestamp, matches: packet.signature.matches(key) }
    // 10 us units since 2015 -> the ms sign() takes; the next reply is then at least 1 ms above it.
    if (out.signature.matches) {
      lastSignedMs = Math.max(lastSignedMs, mavlink.MavLinkProtocolV2.SIGNATURE_START_TIME + Math.floor(out.signature.timestamp / 100))
    }
  }
  process.stdout.write(JSON.stringify(out) + '\n')
})

const socket = dgram.createSocket('udp4')
function reply(address, port) {
  for (const m of replies) {
    let frame = encodeJson(m, replySeq++, key ? mavlink.MavLinkProtocolV2.IFLAG_SIGNED : 0)
    if (key) {
      // Every signed frame of a stream must be newer than the one before: at least 1 ms apart here.
      lastSignedMs = Math.max(Date.now(), lastSignedMs + 1)
      frame = new mavlink.MavLinkProtocolV2().sign(frame, 0, key, lastSignedMs)
    }
    socket.send(frame, port, address)
  }
}
socket.on('message', (msg, rinfo) => {
  const key = `${rinfo.address}:${rinfo.port}`
  if (!peers.has(key)) {
    peers.set(key, replyEvery > 0 ? setInterval(() => reply(rinfo.address, rinfo.port), replyEvery) : null)
    reply(rinfo.address, rinfo.port)
  }
  input.write(msg)
})
socket.bind(port, '127.0.0.1', () => {
  process.stdout.write(JSON.stringify({ listening: socket.address().port }) + '\n')
})

let done = false
function finish() {
  if (done) return
  done = true
  for (const timer of peers.values()) if (timer) clearInterval(timer)
  socket.close()
  input.end()
  // Let the stream deliver what is buffered, then report and leave.
  setImmediate(() => {
    process.stdout.write(JSON.stringify({ crc_errors: crcErrors }) + '\n')
    process.exit(0)
  })
}
process.stdin.on('end', finish)
process.stdin.on('close', finish)
process.stdin.resume()
process.on('SIGTERM', finish)
process.on('SIGINT', finish)

#!/usr/bin/env node
'use strict'
// node-mavlink plays an autopilot with a clock of its own, for the TIMESYNC tests:
//   autopilot.js --port N [--offset-ms O] [--jitter-ms J] [--delay-ms D] [--slow-every K] [--duration-ms T]
// Its clock is this machine's monotonic clock (process.hrtime, CLOCK_MONOTONIC, the clock of C++'s
// steady_clock on Linux) plus O ms. Every 20 ms it sends to 127.0.0.1:N LOCAL_POSITION_NED, ATTITUDE
// and DISTANCE_SENSOR stamped (time_boot_ms) D ms before they are sent, as a slow link would deliver
// them, with x = (time_boot_ms - boot_ms0) / 1000 (1 m/s north), and a HEARTBEAT every 0.5 s.
// It answers TIMESYNC requests (tc1 = its clock at arrival plus uniform noise of +-J ms, ts1
// mirrored, addressed to the requester), every K-th one 30 ms late; and asks the other side every
// 250 ms, estimating that side's clock from the answers.
// Prints {"started":true,"boot_ms0":B} at the start and, when done (after T ms),
// {"sent":S,"answered":A,"answers_heard":H,"peer_offset_ms_median":M} (M: the other side's clock
// minus ours, from its answers; null without one).
const dgram = require('node:dgram')
const { PassThrough } = require('node:stream')
const { mavlink, packetJson, encodeJson } = require('./common')

const args = process.argv.slice(2)
const opt = { port: 0, offsetMs: 0, jitterMs: 0, delayMs: 0, slowEvery: 0, durationMs: 5000 }
for (let i = 0; i < args.length; ++i) {
  const v = Number(args[i + 1])
  if (args[i] === '--port') opt.port = v
  else if (args[i] === '--offset-ms') opt.offsetMs = v
  else if (args[i] === '--jitter-ms') opt.jitterMs = v
  else if (args[i] === '--delay-ms') opt.delayMs = v
  else if (args[i] === '--slow-every') opt.slowEvery = v
  else if (args[i] === '--duration-ms') opt.durationMs = v
  else {
    process.stderr.write(`autopilot.js: unknown argument ${args[i]}\n`)
    process.exit(2)
  }
  ++i
}
if (!opt.port) {
  process.stderr.write('usage: autopilot.js --port N [--offset-ms O] [--jitter-ms J] [--delay-ms D] [--slow-every K] [--duration-ms T]\n')
  process.exit(2)
}

const offsetNs = BigInt(Math.round(opt.offsetMs * 1e6))
const clockNs = () => process.hrtime.bigint() + offsetNs
const bootMs = () => Number((clockNs() - BigInt(Math.round(opt.delayMs * 1e6))) / 1000000n)
const bootMs0 = bootMs()
const SYSID = 1
const COMPID = 1
let seq = 0
let sent = 0
let answered = 0
const requests = new Set()
const peerOffsets = []
const socket = dgram.createSocket('udp4')
const send = m => {
  socket.send(encodeJson({ sysid: SYSID, compid: COMPID, ...m }, seq++), opt.port, '127.0.0.1')
  ++sent
}
process.stdout.write(JSON.stringify({ started: true, boot_ms0: bootMs0 }) + '\n')

const input = new PassThrough()
mavlink.createMavLinkStream(input).on('data', packet => {
  const p = packetJson(packet)
  if (p.name !== 'TIMESYNC') return
  const tc1 = BigInt(p.fields.tc1)
  const ts1 = BigInt(p.fields.ts1)
  const arrival = clockNs()
  if (tc1 === 0n) { // a request
    const noise = BigInt(Math.round((Math.random() * 2 - 1) * opt.jitterMs * 1e6))
    const answer = { name: 'TIMESYNC', fields: { tc1: (arrival + noise).toString(), ts1: ts1.toString(), target_system: p.sysid, target_component: p.compid } }
    ++answered
    if (opt.slowEvery > 0 && answered % opt.slowEvery === 0) setTimeout(() => send(answer), 30)
    else send(answer)
  } else if (requests.has(ts1) && p.fields.target_system === SYSID) { // an answer to us
    requests.delete(ts1)
    if (arrival - ts1 < 10000000n) peerOffsets.push(Number(tc1 - (ts1 + (arrival - ts1) / 2n)) / 1e6)
  }
})
socket.on('message', msg => input.write(msg))

let tick = 0
const telemetry = setInterval(() => {
  const t = bootMs()
  if (tick++ % 25 === 0) send({ name: 'HEARTBEAT', fields: { type: 2, autopilot: 12, mavlink_version: 3 } })
  send({ name: 'LOCAL_POSITION_NED', fields: { time_boot_ms: t, x: (t - bootMs0) / 1000, y: 0, z: -20, vx: 1, vy: 0, vz: 0 } })
  send({ name: 'ATTITUDE', fields: { time_boot_ms: t, roll: 0, pitch: 0, yaw: 0 } })
  send({ name: 'DISTANCE_SENSOR', fields: { time_boot_ms: t, min_distance: 20, max_distance: 4000, current_distance: 2000, orientation: 25 } })
}, 20)
const asking = setInterval(() => {
  const ts1 = clockNs()
  requests.add(ts1)
  send({ name: 'TIMESYNC', fields: { tc1: '0', ts1: ts1.toString(), target_system: 1, target_component: 191 } })
}, 250)

let done = false
function finish() {
  if (done) return
  done = true
  clearInterval(telemetry)
  clearInterval(asking)
  peerOffsets.sort((a, b) => a - b)
  const median = peerOffsets.length ? peerOffsets[Math.floor(peerOffsets.length / 2)] : null
  process.stdout.write(JSON.stringify({ sent, answered, answers_heard: peerOffsets.length, peer_offset_ms_median: median }) + '\n')
  socket.close()
  process.exit(0)
}
setTimeout(finish, opt.durationMs)
process.on('SIGTERM', finish)

// A Foxglove WebSocket client for tests/test_live.py, built on the protocol's own
// client library (@foxglove/ws-protocol) and Foxglove's own ROS 2 reader: it
// subscribes to the topics named on the command line ("*": every channel the server
// advertises), decodes every message with the schema its channel advertised, notes
// when each came on this host's clock (for the pacing), the server's time messages,
// the channels unadvertised, the subprotocol chosen, the close code and reason, and
// prints one JSON summary when the server goes away (or at the timeout).
//
// node client.js ws://127.0.0.1:PORT TOPIC[,TOPIC...]|* TIMEOUT_MS [SUBPROTOCOL,...]
"use strict";
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const { parse } = require("@foxglove/rosmsg");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");
const WebSocket = require("ws");

const [url, topicList, timeoutMs, protocolList] = process.argv.slice(2);
const every = topicList === "*";
const wanted = new Set(topicList.split(","));
// foxglove-sdk 0.30 names the protocol foxglove.sdk.v1; this client library (its
// latest release) still offers only the older name, with the same messages. Offer
// both by default: the server picks the one it speaks.
const protocols = protocolList
  ? protocolList.split(",")
  : ["foxglove.sdk.v1", FoxgloveClient.SUPPORTED_SUBPROTOCOL];
const ws = new WebSocket(url, protocols);
const client = new FoxgloveClient({ ws });
const subscriptions = new Map(); // id -> { topic, reader }
const channelTopics = new Map(); // channel id -> topic
const summary = {
  advertised: {},
  topics: {},
  errors: [],
  time: { count: 0, first_ns: null, last_ns: null, backwards: 0 },
  unadvertised: [],
  close: null,
  protocol: null, // the subprotocol the server's handshake chose
  // Per message, in arrival order: [log time ns (string), wall ms on this host].
  first: null,
  last: null,
  messages: 0,
};
let lastTime = null;

function wallMs() {
  return Number(process.hrtime.bigint()) / 1e6;
}

client.on("advertise", (channels) => {
  for (const channel of channels) {
    channelTopics.set(channel.id, channel.topic);
    summary.advertised[channel.topic] = {
      encoding: channel.encoding,
      schemaName: channel.schemaName,
      schemaEncoding: channel.schemaEncoding,
    };
    if (!every && !wanted.has(channel.topic)) continue;
    let reader;
    try {
      reader = new MessageReader(parse(channel.schema, { ros2: true }));
    } catch (err) {
      summary.errors.push(`${channel.topic}: schema: ${err}`);
      continue;
    }
    const id = client.subscribe(channel.id);
    subscriptions.set(id, { topic: channel.topic, reader });
  }
  // Tell the test the subscriptions are in: it may start the run now.
  process.stderr.write("subscribed\n");
});

client.on("unadvertise", (ids) => {
  for (const id of ids) summary.unadvertised.push(channelTopics.get(id) ?? String(id));
});

client.on("time", ({ timestamp }) => {
  const t = BigInt(timestamp);
  summary.time.count += 1;
  summary.time.first_ns ??= t.toString();
  summary.time.last_ns = t.toString();
  if (lastTime !== null && t < lastTime) summary.time.backwards += 1;
  lastTime = t;
});

client.on("message", ({ subscriptionId, timestamp, data }) => {
  const wall = wallMs();
  const sub = subscriptions.get(subscriptionId);
  if (sub === undefined) return;
  const entry = (summary.topics[sub.topic] ??= { count: 0, first_ns: null, last_ns: null });
  try {
    const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
    const msg = sub.reader.readMessage(bytes);
    entry.count += 1;
    const t = timestamp.toString();
    entry.first_ns ??= t;
    entry.last_ns = t;
    summary.first ??= [t, wall];
    summary.last = [t, wall];
    summary.messages += 1;
    if (msg.format !== undefined && msg.data !== undefined) {
      entry.format = msg.format;
      entry.magic = Array.from(msg.data.slice(0, 3));
      entry.stamp_sec = msg.header.stamp.sec;
    }
    if (msg.points !== undefined) {
      entry.boxes = (entry.boxes ?? 0) + msg.points.length;
    }
  } catch (err) {
    summary.errors.push(`${sub.topic}: ${err}`);
  }
});

client.on("error", (err) => summary.errors.push(String(err && err.message ? err.message : err)));
ws.on("unexpected-response", (_req, res) => {
  summary.close = { refused: res.statusCode };
  finish();
});

ws.on("open", () => {
  summary.protocol = ws.protocol;
});

let done = false;
function finish() {
  if (done) return;
  done = true;
  process.stdout.write(JSON.stringify(summary) + "\n");
  process.exit(0);
}
client.on("close", (event) => {
  summary.close ??= event.reason ? { code: event.code, reason: event.reason } : { code: event.code };
  finish();
});
setTimeout(finish, Number(timeoutMs));

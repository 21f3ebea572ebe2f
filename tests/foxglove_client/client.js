// A Foxglove WebSocket client for tests/test_live.py, built on the protocol's own
// client library (@foxglove/ws-protocol) and Foxglove's own ROS 2 reader: it
// subscribes to the topics named on the command line, decodes every message as it
// comes, and prints one JSON summary when the server goes away (or at the timeout).
//
// node client.js ws://127.0.0.1:PORT TOPIC[,TOPIC...] TIMEOUT_MS
"use strict";
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const { parse } = require("@foxglove/rosmsg");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");
const WebSocket = require("ws");

const [url, topicList, timeoutMs] = process.argv.slice(2);
const wanted = new Set(topicList.split(","));
// foxglove-sdk 0.30 names the protocol foxglove.sdk.v1; this client library (its
// latest release) still offers only the older name, with the same messages. Offer
// both: the server picks the one it speaks.
const ws = new WebSocket(url, ["foxglove.sdk.v1", FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
const subscriptions = new Map(); // id -> { topic, reader }
const summary = { advertised: {}, topics: {}, errors: [] };

client.on("advertise", (channels) => {
  for (const channel of channels) {
    summary.advertised[channel.topic] = {
      encoding: channel.encoding,
      schemaName: channel.schemaName,
      schemaEncoding: channel.schemaEncoding,
    };
    if (!wanted.has(channel.topic)) continue;
    const reader = new MessageReader(parse(channel.schema, { ros2: true }));
    const id = client.subscribe(channel.id);
    subscriptions.set(id, { topic: channel.topic, reader });
  }
  // Tell the test the subscriptions are in: it may start the run now.
  process.stderr.write("subscribed\n");
});

client.on("message", ({ subscriptionId, timestamp, data }) => {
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
    if (msg.format !== undefined && msg.data !== undefined) {
      entry.format = msg.format;
      entry.magic = Array.from(msg.data.slice(0, 3));
      entry.stamp_sec = msg.header.stamp.sec;
    }
    if (msg.points !== undefined) {
      entry.boxes = (entry.boxes ?? 0) + msg.points.length;
    }
  } catch (err) {
    summary.errors.push(String(err));
  }
});

client.on("error", (err) => summary.errors.push(String(err && err.message ? err.message : err)));

let done = false;
function finish() {
  if (done) return;
  done = true;
  process.stdout.write(JSON.stringify(summary) + "\n");
  process.exit(0);
}
client.on("close", finish);
setTimeout(finish, Number(timeoutMs));

// Decode every message of MCAP files with Foxglove's own readers: @mcap/core for the
// container, @foxglove/rosmsg (ros2: true) for the ros2msg schemas and
// @foxglove/rosmsg2-serialization for the CDR. Prints one JSON object per file:
// per topic its schema name, channel metadata keys, messages decoded and the first
// error. Exit status 1 when any message or schema fails. Used by
// tests/log/test_foxglove_decode.py; install with `npm ci` in this folder.
import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import { decompress as zstd } from "fzstd";
import lz4 from "lz4js";

const decompressHandlers = {
  zstd: (buffer) => zstd(buffer),
  lz4: (buffer, size) => new Uint8Array(lz4.decompress(buffer, Number(size))),
};

async function decodeFile(path) {
  const handle = await open(path, "r");
  const readable = {
    size: async () => BigInt((await handle.stat()).size),
    read: async (offset, length) => {
      const out = new Uint8Array(Number(length));
      await handle.read(out, 0, Number(length), Number(offset));
      return out;
    },
  };
  const out = { file: path, topics: {}, ok: true };
  try {
    const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
    const readers = new Map();
    for (const channel of reader.channelsById.values()) {
      const schema = reader.schemasById.get(channel.schemaId);
      const entry = {
        schema: schema?.name ?? null,
        metadata: [...channel.metadata.keys()].sort(),
        decoded: 0,
        error: null,
      };
      out.topics[channel.topic] = entry;
      try {
        if (schema?.encoding !== "ros2msg") throw new Error(`schema encoding ${schema?.encoding}`);
        const text = new TextDecoder().decode(schema.data);
        readers.set(channel.id, new MessageReader(parse(text, { ros2: true })));
      } catch (err) {
        entry.error = `schema: ${err.message}`;
        out.ok = false;
      }
    }
    for await (const message of reader.readMessages()) {
      const channel = reader.channelsById.get(message.channelId);
      const entry = out.topics[channel.topic];
      const messageReader = readers.get(message.channelId);
      if (!messageReader) continue;
      try {
        messageReader.readMessage(message.data);
        entry.decoded += 1;
      } catch (err) {
        entry.error ??= `message: ${err.message}`;
        out.ok = false;
      }
    }
  } finally {
    await handle.close();
  }
  return out;
}

let ok = true;
for (const path of process.argv.slice(2)) {
  const result = await decodeFile(path);
  ok &&= result.ok;
  console.log(JSON.stringify(result));
}
process.exit(ok ? 0 : 1);

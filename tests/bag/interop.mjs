// Interoperability with @mcap/core (the MCAP project's own TypeScript library).
//   node interop.mjs read FILE EXPECTED_MESSAGES  -> reads FILE with McapIndexedReader and
//        McapStreamReader (CRCs validated), checks the message count; exit 0 when all agree.
//   node interop.mjs write FILE                   -> writes 100 messages on 2 topics (zstd chunks).
//   node interop.mjs foxglove FILE                -> decodes every foxglove.* channel with the
//        schema the file carries (protobufjs from its FileDescriptorSet, as Foxglove does) and
//        checks what Foxglove's Image and 3D panels need; prints a JSON summary.
// Needs NODE_PATH or a node_modules with @mcap/core, fzstd and lz4js.
import { McapIndexedReader, McapStreamReader, McapWriter } from "@mcap/core";
import { decompress as zstdDecompress, } from "fzstd";
import lz4 from "lz4js";
import { open, readFile, writeFile } from "node:fs/promises";

const decompressHandlers = {
  zstd: (buf, size) => zstdDecompress(buf, new Uint8Array(Number(size))),
  lz4: (buf, size) => Uint8Array.from(lz4.decompress(buf, Number(size))),
};

function fail(msg) {
  console.error("interop: " + msg);
  process.exit(1);
}

async function readMode(path, expected) {
  const fh = await open(path, "r");
  const size = BigInt((await fh.stat()).size);
  const readable = {
    size: async () => size,
    read: async (offset, length) => {
      const buf = new Uint8Array(Number(length));
      await fh.read(buf, 0, Number(length), Number(offset));
      return buf;
    },
  };
  const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
  let indexed = 0;
  let last = -1n;
  for await (const m of reader.readMessages({ validateCrcs: true })) {
    if (m.logTime < last) fail("indexed messages out of order");
    last = m.logTime;
    indexed++;
  }
  await fh.close();
  const stream = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  stream.append(await readFile(path));
  let streamed = 0;
  let sawFooter = false;
  for (let rec; (rec = stream.nextRecord()); ) {
    if (rec.type === "Message") streamed++;
    if (rec.type === "Footer") sawFooter = true;
  }
  if (!stream.done() || !sawFooter) fail("stream reader did not reach the footer");
  const stats = reader.statistics;
  console.log(JSON.stringify({ indexed, streamed, statistics: stats ? Number(stats.messageCount) : null,
    channels: reader.channelsById.size, schemas: reader.schemasById.size, chunks: reader.chunkIndexes.length }));
  if (indexed !== expected || streamed !== expected) fail(`expected ${expected} messages, indexed ${indexed}, streamed ${streamed}`);
  if (stats && Number(stats.messageCount) !== expected) fail("statistics disagree");
}

async function writeMode(path) {
  const chunks = [];
  let position = 0n;
  const writable = {
    position: () => position,
    write: async (buf) => { chunks.push(Buffer.from(buf)); position += BigInt(buf.byteLength); },
  };
  const writer = new McapWriter({ writable, chunkSize: 2048, useStatistics: true, useChunks: true,
    compressChunk: undefined });
  await writer.start({ profile: "", library: "@mcap/core interop test" });
  const schemaId = await writer.registerSchema({ name: "modelcap.msgs.Pose", encoding: "protobuf",
    data: new Uint8Array([1, 2, 3]) });
  const a = await writer.registerChannel({ topic: "/pose", schemaId, messageEncoding: "protobuf", metadata: new Map() });
  const b = await writer.registerChannel({ topic: "/log", schemaId: 0, messageEncoding: "json", metadata: new Map([["k", "v"]]) });
  for (let i = 0; i < 100; i++) {
    await writer.addMessage({ channelId: i % 2 ? a : b, sequence: i, logTime: BigInt(1000 + (i * 37) % 100),
      publishTime: BigInt(i), data: new TextEncoder().encode(`message ${i}`) });
  }
  await writer.end();
  await writeFile(path, Buffer.concat(chunks));
}

async function foxgloveMode(path) {
  const protobuf = (await import("protobufjs")).default;
  const descriptor = (await import("protobufjs/ext/descriptor/index.js")).default;
  const data = await readFile(path);
  const readable = {
    size: async () => BigInt(data.byteLength),
    read: async (offset, length) => new Uint8Array(data.buffer, data.byteOffset + Number(offset), Number(length)),
  };
  const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
  const types = new Map();  // schema id -> protobufjs Type
  for (const [id, schema] of reader.schemasById) {
    if (!schema.name.startsWith("foxglove.")) continue;
    if (schema.encoding !== "protobuf") fail(`${schema.name}: schema encoding ${schema.encoding}`);
    const root = protobuf.Root.fromDescriptor(descriptor.FileDescriptorSet.decode(schema.data));
    types.set(id, root.lookupType(schema.name));
  }
  const summary = {};
  const frames = new Set();
  for await (const m of reader.readMessages({ validateCrcs: true })) {
    const channel = reader.channelsById.get(m.channelId);
    const type = types.get(channel.schemaId);
    if (!type) continue;
    // Field names as the schema spells them (protobufjs keeps them from a descriptor).
    const msg = type.toObject(type.decode(m.data), { longs: Number, defaults: true });
    const name = reader.schemasById.get(channel.schemaId).name;
    summary[name] = (summary[name] ?? 0) + 1;
    const where = `${channel.topic} (${name})`;
    if (name === "foxglove.CompressedImage") {
      if (!["jpeg", "png", "webp"].includes(msg.format)) fail(`${where}: format '${msg.format}'`);
      if (!msg.data.length || !msg.frame_id) fail(`${where}: no data or frame_id`);
      const magic = msg.format === "png" ? [0x89, 0x50] : [0xff, 0xd8];
      if (msg.data[0] !== magic[0] || msg.data[1] !== magic[1]) fail(`${where}: data is not ${msg.format}`);
    } else if (name === "foxglove.RawImage") {
      if (msg.step * msg.height !== msg.data.length) fail(`${where}: step x height != data`);
    } else if (name === "foxglove.CameraCalibration") {
      if (msg.K.length !== 9 || msg.P.length !== 12 || msg.R.length !== 9) fail(`${where}: K, R or P size`);
      if (!(msg.width > 0 && msg.height > 0) || !msg.frame_id) fail(`${where}: size or frame_id`);
      if (!(msg.K[0] > 0 && msg.K[4] > 0)) fail(`${where}: focal lengths`);
    } else if (name === "foxglove.FrameTransforms") {
      for (const t of msg.transforms) {
        const q = t.rotation;
        const norm = Math.hypot(q.x, q.y, q.z, q.w);
        if (Math.abs(norm - 1) > 1e-6) fail(`${where}: rotation of ${t.child_frame_id} not unit (${norm})`);
        if (!t.parent_frame_id || !t.child_frame_id) fail(`${where}: frame ids`);
        frames.add(`${t.parent_frame_id}->${t.child_frame_id}`);
      }
    }
  }
  console.log(JSON.stringify({ decoded: summary, transforms: [...frames].sort() }));
}

const [mode, path, expected] = process.argv.slice(2);
if (mode === "read") await readMode(path, Number(expected));
else if (mode === "write") await writeMode(path);
else if (mode === "foxglove") await foxgloveMode(path);
else fail("usage: interop.mjs read FILE N | write FILE | foxglove FILE");

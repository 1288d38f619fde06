// A Foxglove WebSocket client made of others' packages, for skin_viz's live-server test.
//
// node client.js URL SECONDS TOPIC=COUNT...: connects with @foxglove/ws-protocol, subscribes to
// each TOPIC, decodes its CDR messages with @foxglove/rosmsg2-serialization from the ros2msg
// schema the server advertised, and prints one JSON object: per topic the schema name, the
// number received and decoded, and the first and last message decoded. It exits when every topic
// has COUNT messages (0), or after SECONDS (1), on a decode error (2), or on SIGTERM (3).
'use strict';

const { FoxgloveClient } = require('@foxglove/ws-protocol');
const { parse } = require('@foxglove/rosmsg');
const { MessageReader } = require('@foxglove/rosmsg2-serialization');
const WebSocket = require('ws');

const [url, seconds, ...wanted] = process.argv.slice(2);
const targets = new Map(wanted.map((arg) => {
  const [topic, count] = arg.split('=');
  return [topic, Number(count)];
}));
const topics = {};
const readers = new Map();  // by subscription id
const subscribed = new Set();  // channel ids
const advertised = [];

function finish(code, reason) {
  process.stdout.write(JSON.stringify({ reason, advertised, topics }) + '\n');
  process.exit(code);
}

// BigInt (64-bit integers) and typed arrays are printed as numbers and lists.
function plain(value) {
  return JSON.parse(JSON.stringify(value, (_, v) => {
    if (typeof v === 'bigint') return Number(v);
    if (ArrayBuffer.isView(v)) return Array.from(v);
    return v;
  }));
}

// foxglove-sdk's server speaks the protocol as 'foxglove.sdk.v1' (the same messages as
// 'foxglove.websocket.v1', renamed); ws-protocol 0.7.5 on takes the subprotocol the socket offers.
const client = new FoxgloveClient({
  ws: new WebSocket(url, ['foxglove.sdk.v1', FoxgloveClient.SUPPORTED_SUBPROTOCOL]),
});
client.on('error', (error) => finish(1, `connection error: ${error}`));
client.on('close', () => finish(1, 'server closed the connection'));
client.on('advertise', (channels) => {
  for (const channel of channels) {
    advertised.push(channel.topic);
    if (!targets.has(channel.topic) || subscribed.has(channel.id)) continue;
    subscribed.add(channel.id);
    if (channel.encoding !== 'cdr' || channel.schemaEncoding !== 'ros2msg') {
      finish(2, `${channel.topic}: encoding ${channel.encoding}/${channel.schemaEncoding}`);
    }
    const reader = new MessageReader(parse(channel.schema, { ros2: true }));
    readers.set(client.subscribe(channel.id), { topic: channel.topic, reader });
    topics[channel.topic] = { schema: channel.schemaName, received: 0, first: null, last: null };
  }
});
client.on('message', ({ subscriptionId, data }) => {
  const entry = readers.get(subscriptionId);
  if (!entry) return;
  const record = topics[entry.topic];
  let message;
  try {
    message = entry.reader.readMessage(
      new Uint8Array(data.buffer, data.byteOffset, data.byteLength));
  } catch (error) {
    finish(2, `${entry.topic}: cannot decode message ${record.received + 1}: ${error}`);
  }
  record.received += 1;
  if (record.first === null) record.first = plain(message);
  record.last = plain(message);
  for (const [topic, count] of targets) {
    if (!topics[topic] || topics[topic].received < count) return;
  }
  finish(0, 'every topic reached its count');
});
setTimeout(() => finish(1, `timed out after ${seconds} s`), Number(seconds) * 1000);
process.on('SIGTERM', () => finish(3, 'stopped'));

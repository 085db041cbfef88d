#include <google/protobuf/descriptor.pb.h>
#include <gtest/gtest.h>
#include <zmq.hpp>

#include <chrono>
#include <cstring>
#include <thread>
#include <vector>

#include "../../common/graph/src/frame_pool.hpp"  // internal, header-only
#include "blob.pb.h"
#include "graph.pb.h"
#include "header.pb.h"
#include "image.pb.h"
#include "modelcap/graph/bytes_fields.hpp"
#include "modelcap/graph/dynamic.hpp"
#include "modelcap/graph/names.hpp"
#include "modelcap/graph/params.hpp"
#include "modelcap/graph/registry.hpp"
#include "modelcap/graph/type_support.hpp"

namespace modelcap {
namespace {

TEST(Names, ResolveAgainstNamespace) {
  EXPECT_EQ(*resolveName("/", "image"), "/image");
  EXPECT_EQ(*resolveName("/studio_a", "camera/front/image"), "/studio_a/camera/front/image");
  EXPECT_EQ(*resolveName("/studio_a", "/clock"), "/clock");
  EXPECT_EQ(*resolveName("studio_a/", "x/"), "/studio_a/x");
  EXPECT_FALSE(resolveName("/", "a//b").isOk());
  EXPECT_FALSE(resolveName("/", "bad name").isOk());
  Remaps r;
  ASSERT_TRUE(r.add("/s", "image:=/raw").isOk());
  EXPECT_EQ(r.apply("/s/image"), "/raw");
  EXPECT_EQ(r.apply("/s/other"), "/s/other");
  EXPECT_FALSE(r.add("/", "nonsense").isOk());
}

TEST(Params, DeclareOverridesAndErrors) {
  ParamSet p;
  ASSERT_TRUE(p.addOverride("rate=2.5").isOk());
  ASSERT_TRUE(p.addOverride("count=7").isOk());
  ASSERT_TRUE(p.addOverride("gains=[1, 2,3]").isOk());
  EXPECT_DOUBLE_EQ(p.declare("rate", 10.0, "rate"), 2.5);
  EXPECT_EQ(p.declare("count", int64_t{1}, "n"), 7);
  EXPECT_EQ(p.declare("mode", "fast", "m"), "fast");
  EXPECT_EQ(p.declare("gains", std::vector<double>{}, "g"), (std::vector<double>{1, 2, 3}));
  EXPECT_TRUE(p.check().isOk());
  EXPECT_NE(p.helpText().find("rate"), std::string::npos);
  EXPECT_NE(p.helpText().find("default 10"), std::string::npos);
}

TEST(Params, StringListsTakeBothSpellings) {
  using L = std::vector<std::string>;
  ParamSet p;
  ASSERT_TRUE(p.addOverride("views=[front, left]").isOk());  // as a launch file's YAML list
  ASSERT_TRUE(p.addOverride("more=back,right").isOk());      // as --param
  ASSERT_TRUE(p.addOverride("none=[]").isOk());
  ASSERT_TRUE(p.addOverride("bad=[a,,b]").isOk());
  ASSERT_TRUE(p.addOverride("nested=[a,[b]]").isOk());
  EXPECT_EQ(p.declare("views", L{"x"}, "v"), (L{"front", "left"}));
  EXPECT_EQ(p.declare("more", L{}, "v"), (L{"back", "right"}));
  EXPECT_EQ(p.declare("none", L{"x"}, "v"), L{});
  EXPECT_EQ(p.declare("bad", L{"d"}, "v"), (L{"a", "b"}));  // empty items skipped
  EXPECT_EQ(p.declare("nested", L{"d"}, "v"), L{"d"});
  EXPECT_EQ(p.declare("unset", L{"a", "b"}, "v"), (L{"a", "b"}));
  const Status s = p.check();
  EXPECT_NE(s.message().find("lists do not nest"), std::string::npos) << s.message();
  EXPECT_NE(p.helpText().find("string[]"), std::string::npos);
  EXPECT_NE(p.helpText().find("[a, b]"), std::string::npos) << p.helpText();
}

TEST(Params, UnknownAndIllTyped) {
  ParamSet p;
  ASSERT_TRUE(p.addOverride("count=seven").isOk());
  ASSERT_TRUE(p.addOverride("colour=red").isOk());
  EXPECT_EQ(p.declare("count", int64_t{3}, "n"), 3);  // the default stays
  Status s = p.check();
  ASSERT_FALSE(s.isOk());
  EXPECT_NE(s.message().find("'seven' is not an integer"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("unknown parameter 'colour'"), std::string::npos) << s.message();
  EXPECT_FALSE(p.addOverride("novalue").isOk());
}

TEST(TypeSupport, HashesAndDescriptorSets) {
  const TypeInfo& h = typeInfoOf<msgs::Header>();
  const TypeInfo& l = typeInfoOf<msgs::Log>();
  EXPECT_EQ(h.name, "modelcap.msgs.Header");
  EXPECT_NE(h.schemaHash, l.schemaHash);
  EXPECT_EQ(&h, &typeInfoOf<msgs::Header>());  // cached
  google::protobuf::FileDescriptorSet set;
  ASSERT_TRUE(set.ParseFromString(l.descriptorSet));
  // graph.proto imports header.proto: dependencies come first.
  ASSERT_EQ(set.file_size(), 2);
  EXPECT_EQ(set.file(0).name(), "header.proto");
  EXPECT_EQ(set.file(1).name(), "graph.proto");
}

TEST(Dynamic, DecodesFromADescriptorSetAlone) {
  msgs::Log log;
  log.set_text("hello");
  log.set_level(msgs::Log::WARN);
  log.mutable_header()->set_frame_id("f");
  const std::string bytes = log.SerializeAsString();
  DynamicTypes types;
  ASSERT_TRUE(types.addDescriptorSet(typeInfoOf<msgs::Log>().descriptorSet).isOk());
  auto m = types.decode("modelcap.msgs.Log", bytes.data(), bytes.size());
  ASSERT_TRUE(m.isOk()) << m.status().toString();
  std::string json = toJson(**m);
  EXPECT_NE(json.find("\"text\":\"hello\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"level\":\"WARN\""), std::string::npos) << json;
  EXPECT_FALSE(types.decode("no.such.Type", bytes.data(), bytes.size()).isOk());
  EXPECT_FALSE(types.addDescriptorSet("garbage").isOk());
}

TEST(Dynamic, TextFormatErrorsSayWhere) {
  msgs::Header h;
  EXPECT_TRUE(fromText("frame_id: \"x\" seq: 3", &h).isOk());
  EXPECT_EQ(h.seq(), 3u);
  Status s = fromText("frame_idd: 1", &h);
  ASSERT_FALSE(s.isOk());
  EXPECT_NE(s.message().find("column"), std::string::npos) << s.message();
}

msgs::MasterRequest registerReq(const std::string& name, uint64_t instance, int timeout = 1000) {
  msgs::MasterRequest r;
  auto* n = r.mutable_register_node()->mutable_node();
  n->set_name(name);
  n->set_instance(instance);
  n->set_heartbeat_timeout_ms(timeout);
  return r;
}

TEST(Registry, MatchesAndEvents) {
  Registry reg(42);
  reg.handle("peerA", registerReq("/a", 1), 0);
  reg.handle("peerB", registerReq("/b", 2), 0);
  msgs::MasterRequest sub;
  sub.mutable_subscribe()->set_node("/b");
  sub.mutable_subscribe()->mutable_subscriber()->set_id(7);
  sub.mutable_subscribe()->mutable_subscriber()->set_topic("/t");
  auto out = reg.handle("peerB", sub, 1);
  ASSERT_EQ(out.size(), 1u);  // no publisher yet: just the reply
  msgs::MasterRequest adv;
  adv.mutable_advertise()->set_node("/a");
  adv.mutable_advertise()->mutable_publisher()->set_id(9);
  adv.mutable_advertise()->mutable_publisher()->set_topic("/t");
  out = reg.handle("peerA", adv, 2);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_EQ(out[0].reply.matches().subscribers_size(), 1);  // the publisher learns of /b
  EXPECT_EQ(out[1].peer, "peerB");                          // /b learns of the publisher
  EXPECT_TRUE(out[1].reply.has_publisher_up());
  // Node /a stops heartbeating: after its timeout it goes and /b hears.
  msgs::MasterRequest hb;
  hb.mutable_heartbeat()->set_name("/b");
  hb.mutable_heartbeat()->set_instance(2);
  reg.handle("peerB", hb, 900);
  EXPECT_TRUE(reg.expire(1000).empty());
  out = reg.expire(1003);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].reply.has_publisher_down());
  EXPECT_EQ(reg.state().nodes_size(), 1);
}

TEST(Registry, UnknownNodeIsAskedToReregister) {
  Registry reg(1);
  msgs::MasterRequest hb;
  hb.mutable_heartbeat()->set_name("/ghost");
  auto out = reg.handle("p", hb, 0);
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].reply.reregister());
  // A respawned node (new instance) replaces the old one's registrations.
  reg.handle("p1", registerReq("/n", 1), 0);
  reg.handle("p2", registerReq("/n", 2), 0);
  EXPECT_EQ(reg.state().nodes(0).instance(), 2u);
}

// What the master stores is bounded and printable: names with a newline or an escape
// sequence, junk endpoints and types, a 2 MB descriptor set and a client-chosen heartbeat
// timeout of an hour are refused with the reason, and nothing of them is stored.
TEST(Registry, RefusesWhatItMustNotStore) {
  Registry reg(1);
  auto refused = [&](const msgs::MasterRequest& r, const std::string& why) {
    auto out = reg.handle("p", r, 0);
    ASSERT_FALSE(out.empty());
    EXPECT_FALSE(out[0].reply.ok()) << why;
    EXPECT_NE(out[0].reply.error().find("refused"), std::string::npos) << out[0].reply.error();
  };
  refused(registerReq("/evil\nnode", 1), "newline");
  refused(registerReq("/evil\x1b[31mred", 1), "ANSI escape");
  refused(registerReq("relative", 1), "not absolute");
  refused(registerReq(std::string(300, 'a').insert(0, "/"), 1), "too long");
  msgs::MasterRequest hour = registerReq("/slow", 1);
  hour.mutable_register_node()->mutable_node()->set_heartbeat_timeout_ms(3600000);
  refused(hour, "heartbeat timeout");
  EXPECT_EQ(reg.state().nodes_size(), 0);

  reg.handle("p", registerReq("/ok", 1), 0);
  auto advertise = [](const std::function<void(msgs::PublisherInfo*)>& edit) {
    msgs::MasterRequest adv;
    adv.mutable_advertise()->set_node("/ok");
    auto* p = adv.mutable_advertise()->mutable_publisher();
    p->set_id(9);
    p->set_topic("/t");
    p->set_type("modelcap.msgs.Header");
    p->set_tcp_endpoint("tcp://127.0.0.1:5555");
    edit(p);
    return adv;
  };
  refused(advertise([](msgs::PublisherInfo* p) { p->set_descriptor_set(std::string(2 << 20, 'x')); }),
          "descriptor set");
  refused(advertise([](msgs::PublisherInfo* p) { p->set_tcp_endpoint("gopher://x"); }), "endpoint");
  refused(advertise([](msgs::PublisherInfo* p) { p->set_type("bad type\n"); }), "type");
  refused(advertise([](msgs::PublisherInfo* p) { p->set_topic("/t\x1b"); }), "topic");
  EXPECT_EQ(reg.state().topics_size(), 0);
  auto ok = reg.handle("p", advertise([](msgs::PublisherInfo*) {}), 0);
  EXPECT_TRUE(ok[0].reply.ok()) << ok[0].reply.error();
  EXPECT_EQ(reg.state().topics_size(), 1);
}

msgs::Image sampleImage() {
  msgs::Image m;
  m.mutable_header()->set_frame_id("front");
  m.mutable_header()->set_seq(7);
  m.set_width(640);
  m.set_height(480);
  m.set_encoding("png");
  m.set_data(std::string(5000, 'd') + "end");
  return m;
}

const uint8_t* bytesOf(const std::string& s) {
  return reinterpret_cast<const uint8_t*>(s.data());
}

TEST(BytesFields, ABorrowingParseLeavesTheFieldInTheDataAndReadsTheRest) {
  const msgs::Image m = sampleImage();
  const std::string wire = m.SerializeAsString();
  msgs::Image got;
  got.set_encoding("stale");  // cleared by the parse
  std::vector<BytesField> borrowed;
  ASSERT_TRUE(
      parseBorrowing(bytesOf(wire), wire.size(), {msgs::Image::kDataFieldNumber}, got, borrowed));
  ASSERT_EQ(borrowed.size(), 1u);
  EXPECT_EQ(borrowed[0].number, msgs::Image::kDataFieldNumber);
  EXPECT_EQ(borrowed[0].bytes, m.data());
  // In place: the view points into the serialized data, no copy.
  EXPECT_GE(borrowed[0].bytes.data(), wire.data());
  EXPECT_LE(borrowed[0].bytes.data() + borrowed[0].bytes.size(), wire.data() + wire.size());
  EXPECT_TRUE(got.data().empty());
  msgs::Image expected = m;
  expected.clear_data();
  EXPECT_EQ(got.SerializeAsString(), expected.SerializeAsString());
}

TEST(BytesFields, FieldsOnEitherSideAndRepeatsAreParsedAsProtobufWould) {
  // The borrowed field in the middle of the data, twice (the last occurrence counts), and
  // the header split in two pieces (a parse merges them).
  msgs::Image a, b, c;
  a.mutable_header()->set_frame_id("left");
  a.set_data("first");
  b.set_width(3);
  b.set_data("second");
  c.mutable_header()->set_seq(9);
  c.set_encoding("jpeg");
  const std::string wire = a.SerializeAsString() + b.SerializeAsString() + c.SerializeAsString();
  msgs::Image parsed;
  ASSERT_TRUE(parsed.ParseFromString(wire));
  msgs::Image got;
  std::vector<BytesField> borrowed;
  ASSERT_TRUE(
      parseBorrowing(bytesOf(wire), wire.size(), {msgs::Image::kDataFieldNumber}, got, borrowed));
  EXPECT_EQ(borrowed[0].bytes, parsed.data());
  parsed.clear_data();
  EXPECT_EQ(got.SerializeAsString(), parsed.SerializeAsString());
  EXPECT_EQ(got.header().frame_id(), "left");
  EXPECT_EQ(got.header().seq(), 9u);
}

TEST(BytesFields, AnAbsentFieldIsEmptyAndBadDataIsRefused) {
  msgs::Image m = sampleImage();
  m.clear_data();
  const std::string wire = m.SerializeAsString();
  msgs::Image got;
  std::vector<BytesField> borrowed;
  ASSERT_TRUE(
      parseBorrowing(bytesOf(wire), wire.size(), {msgs::Image::kDataFieldNumber}, got, borrowed));
  ASSERT_EQ(borrowed.size(), 1u);
  EXPECT_TRUE(borrowed[0].bytes.empty());
  EXPECT_EQ(got.width(), 640u);

  const std::string full = sampleImage().SerializeAsString();
  for (size_t cut : {full.size() - 1, full.size() - 100, size_t{3}}) {
    EXPECT_FALSE(parseBorrowing(bytesOf(full), cut, {msgs::Image::kDataFieldNumber}, got, borrowed))
        << "cut at " << cut;
  }
  // A length beyond INT_MAX (2^32 + 5 as a varint) is refused, not read as 5.
  const std::string huge = std::string("\x32\x85\x80\x80\x80\x10") + "abcde";
  msgs::Image refused;
  EXPECT_FALSE(refused.ParseFromString(huge));
  EXPECT_FALSE(
      parseBorrowing(bytesOf(huge), huge.size(), {msgs::Image::kDataFieldNumber}, got, borrowed));
  // A bad field before the borrowed one (field number 0) fails the merge of its segment.
  const std::string fieldZero = std::string("\x00\x01", 2) + full;
  EXPECT_FALSE(parseBorrowing(bytesOf(fieldZero), fieldZero.size(), {msgs::Image::kDataFieldNumber},
                              got, borrowed));
  // An end-group tag at the top level.
  const std::string endGroup = std::string("\x0c") + full;
  EXPECT_FALSE(parseBorrowing(bytesOf(endGroup), endGroup.size(), {msgs::Image::kDataFieldNumber},
                              got, borrowed));
  std::string zeroTag = full;
  zeroTag.push_back('\0');
  EXPECT_FALSE(parseBorrowing(bytesOf(zeroTag), zeroTag.size(), {msgs::Image::kDataFieldNumber},
                              got, borrowed));
  // The same field number with another wire type is not the bytes field: skipped as a parse
  // would refuse or skip it, never borrowed.
  const std::string varintSix = std::string("\x30\x05");  // field 6, varint 5
  EXPECT_EQ(parseBorrowing(bytesOf(varintSix), varintSix.size(), {msgs::Image::kDataFieldNumber},
                           got, borrowed),
            msgs::Image().ParseFromString(varintSix));
  EXPECT_TRUE(borrowed[0].bytes.empty());
}

TEST(BytesFields, WritingFieldsBesideAMessageGivesWhatAParseReadsAsOne) {
  msgs::Image m = sampleImage();
  const std::string data = m.data();
  m.clear_data();
  std::string wire(serializedSizeWith(m, {{msgs::Image::kDataFieldNumber, data}}), '\0');
  auto* end = serializeWith(m, {{msgs::Image::kDataFieldNumber, data}},
                            reinterpret_cast<uint8_t*>(wire.data()));
  EXPECT_EQ(end, reinterpret_cast<uint8_t*>(wire.data()) + wire.size());
  msgs::Image back;
  ASSERT_TRUE(back.ParseFromString(wire));
  EXPECT_EQ(back.data(), data);
  EXPECT_EQ(back.encoding(), "png");
  EXPECT_EQ(back.header().seq(), 7u);
  // And back through a borrowing parse: the field where it was written, the rest as it was.
  msgs::Image meta;
  std::vector<BytesField> borrowed;
  ASSERT_TRUE(parseBorrowing(reinterpret_cast<const uint8_t*>(wire.data()), wire.size(),
                             {msgs::Image::kDataFieldNumber}, meta, borrowed));
  EXPECT_EQ(borrowed[0].bytes, data);
  EXPECT_EQ(meta.SerializeAsString(), m.SerializeAsString());
}

TEST(BytesFields, OnlySingularBytesFieldsCanBeHeldOutside) {
  const auto* image = msgs::Image::descriptor();
  EXPECT_TRUE(checkBytesFields(image, {msgs::Image::kDataFieldNumber}).isOk());
  EXPECT_TRUE(checkBytesFields(msgs::Blob::descriptor(), {msgs::Blob::kDataFieldNumber}).isOk());
  Status noField = checkBytesFields(image, {42});
  EXPECT_NE(noField.message().find("no field number 42"), std::string::npos) << noField.message();
  Status text = checkBytesFields(image, {msgs::Image::kEncodingFieldNumber});
  EXPECT_NE(text.message().find("encoding"), std::string::npos) << text.message();
  EXPECT_NE(text.message().find("only a singular bytes field"), std::string::npos)
      << text.message();
  EXPECT_FALSE(checkBytesFields(image, {6, 6}).isOk());
}

TEST(FramePool, LargeFramesReuseTheirBuffersAfterZeroMqReleasesThem) {
  auto pool = internal::FramePool::create(2, 8u << 20);
  const size_t big = 1u << 20;
  zmq::context_t ctx(1);
  zmq::socket_t a(ctx, zmq::socket_type::pair), b(ctx, zmq::socket_type::pair);
  a.bind("inproc://pool");
  b.connect("inproc://pool");
  const void* first = nullptr;
  for (int i = 0; i < 5; ++i) {
    zmq::message_t m = pool->make(big);
    ASSERT_EQ(m.size(), big);
    std::memset(m.data(), 'a' + i, big);
    if (i == 0)
      first = m.data();
    else
      EXPECT_EQ(m.data(), first) << "a released buffer is reused";
    ASSERT_TRUE(a.send(m, zmq::send_flags::none));
    zmq::message_t r;
    ASSERT_TRUE(b.recv(r));  // inproc hands over the same buffer: no copy
    ASSERT_EQ(r.size(), big);
    EXPECT_EQ(static_cast<const char*>(r.data())[big - 1], 'a' + i);
  }
  EXPECT_EQ(pool->allocations(), 1u);
  EXPECT_EQ(pool->freeCount(), 1u);
  // Small frames are ZeroMQ's own; a buffer outliving its pool is freed, not reused.
  EXPECT_EQ(pool->make(100).size(), 100u);
  zmq::message_t late = pool->make(big);
  zmq::message_t shared;
  shared.copy(late);  // a latched copy shares the buffer
  pool.reset();
  EXPECT_EQ(static_cast<const uint8_t*>(shared.data()), static_cast<const uint8_t*>(late.data()));
}

TEST(FramePool, KeepsAtMostItsLimitOfFreeBuffers) {
  auto pool = internal::FramePool::create(2, 8u << 20);
  {
    std::vector<zmq::message_t> held;
    for (int i = 0; i < 4; ++i) held.push_back(pool->make(1u << 20));
  }
  EXPECT_EQ(pool->allocations(), 4u);
  EXPECT_EQ(pool->freeCount(), 2u);
  // A 5 MiB frame does not take a 1 MiB buffer, and is not kept beyond the byte limit.
  { zmq::message_t m = pool->make(5u << 20); }
  EXPECT_EQ(pool->allocations(), 5u);
  EXPECT_EQ(pool->freeCount(), 2u);
}

TEST(FramePool, BoundsTheBytesInFlight) {
  using std::chrono::milliseconds;
  // 1 MiB frames take buffers of 1 MiB + 1/16: two fit in 3 MiB, three do not.
  auto pool = internal::FramePool::create(4, 8u << 20, 3u << 20);
  const size_t big = 1u << 20;
  std::vector<zmq::message_t> held;
  held.push_back(pool->make(big));
  EXPECT_TRUE(pool->waitForRoom(big, 0, milliseconds(0)));
  held.push_back(pool->make(big));
  EXPECT_FALSE(pool->waitForRoom(big, 0, milliseconds(0))) << "a third frame exceeds the budget";
  EXPECT_TRUE(pool->waitForRoom(big, 2, milliseconds(0)))
      << "frames a latched history keeps do not block the publisher";
  EXPECT_TRUE(pool->waitForRoom(100, 0, milliseconds(0))) << "small frames are not counted";
  // ZeroMQ releases a frame from its I/O thread: that wakes a waiting publisher.
  zmq::message_t sent = std::move(held.back());
  held.pop_back();
  std::thread io([m = std::move(sent)]() mutable { m.rebuild(); });
  EXPECT_TRUE(pool->waitForRoom(big, 0, milliseconds(60000)));
  io.join();
  held.clear();
  EXPECT_EQ(pool->inFlightBytes(), 0u);
  EXPECT_EQ(pool->allocations(), 2u);
}

}  // namespace
}  // namespace modelcap

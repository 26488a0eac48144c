// libFuzzer target: the wire formats of Dobot's TCP/IP protocol as the driver reads them from a
// controller. Every whole 1440 bytes of the input is a real-time feedback packet, what is left
// after the last one a dashboard or motion-port reply. A packet decodes (noexcept) to fields
// that the encoder writes back to the same bytes, every other byte zero; the validation
// accepts exactly the packets with message size 1440, the TestValue and finite QActual, and a
// refusal sets a malformed_packet or test_value fault with a message. A reply is refused only
// with a RobotError(protocol); an accepted one has the command's brackets, names its ErrorID
// (dobot_error_name()), reads back to itself when it is written out again, and the streaming
// ErrorID reader (dobot_reply_error_id()) finds the same ErrorID in it.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>

#include "fuzz_support.hpp"
#include "settle/robot_io/dobot.hpp"
#include "settle/robot_io/fault.hpp"

namespace {

namespace rio = settle::robot_io;
using settle::fuzz::require;

// The byte ranges of dobot_offset the decoder reads.
std::array<bool, rio::kDobotPacketSize> field_bytes() {
  std::array<bool, rio::kDobotPacketSize> in{};
  auto mark = [&](std::size_t at, std::size_t n) {
    for (std::size_t i = at; i < at + n; ++i) in[i] = true;
  };
  namespace o = rio::dobot_offset;
  mark(o::message_size, 2);
  mark(o::robot_mode, 8);
  mark(o::time_stamp, 8);
  mark(o::test_value, 8);
  mark(o::speed_scaling, 8);
  mark(o::tool_accelerometer, 24);
  for (std::size_t at : {o::q_target, o::qd_target, o::q_actual, o::qd_actual}) mark(at, 48);
  for (std::size_t at : {o::brake_status, o::enable_status, o::running_status, o::error_status})
    mark(at, 1);
  return in;
}

void check_packet(const std::uint8_t* bytes) {
  static const std::array<bool, rio::kDobotPacketSize> fields = field_bytes();
  std::array<std::uint8_t, rio::kDobotPacketSize> packet{};
  std::memcpy(packet.data(), bytes, packet.size());
  const rio::DobotFeedback f = rio::decode_dobot_feedback(packet);
  std::array<std::uint8_t, rio::kDobotPacketSize> again{};
  rio::encode_dobot_feedback(f, again);
  for (std::size_t i = 0; i < packet.size(); ++i) {
    require(again[i] == (fields[i] ? packet[i] : 0),
            "a decoded packet encodes back to its field bytes, zero elsewhere");
  }
  rio::Fault fault;
  const bool ok = rio::check_dobot_feedback(f, fault);
  const bool valid = f.message_size == rio::kDobotPacketSize &&
                     f.test_value == rio::kDobotTestValue &&
                     std::all_of(f.q_actual_deg.begin(), f.q_actual_deg.end(),
                                 [](double q) { return std::isfinite(q); });
  require(ok == valid, "the validation accepts exactly size 1440, the TestValue, finite QActual");
  if (ok) {
    require(!fault.is_set(), "an accepted packet sets no fault");
  } else {
    require(
        fault.kind == rio::FaultKind::malformed_packet || fault.kind == rio::FaultKind::test_value,
        "a refused packet is malformed or has the wrong TestValue");
    require(!fault.message().empty(), "a refused packet's fault has a message");
  }
  require(!rio::dobot_mode_name(static_cast<int>(f.robot_mode)).empty(),
          "every robot mode has a name");
}

void check_reply(std::string_view text) {
  rio::DobotReply reply;
  try {
    reply = rio::parse_dobot_reply(text, "fuzz");
  } catch (const rio::RobotError& e) {
    require(e.kind() == rio::FaultKind::protocol, "a reply is refused as a protocol error");
    return;
  }
  require(!reply.command.empty() && reply.command.back() == ')' &&
              reply.command.find('(') != std::string::npos,
          "an accepted reply echoes a command Name(...)");
  require(!rio::dobot_error_name(reply.error_id).empty(), "every ErrorID has a name");
  const std::string written =
      std::to_string(reply.error_id) + ",{" + reply.values + "}," + reply.command + ";";
  try {
    require(rio::parse_dobot_reply(written, "written") == reply,
            "a reply written out again reads back to itself");
  } catch (const rio::RobotError&) {
    settle::fuzz::fail("a reply written out again reads back");
  }
  int id = 0;
  require(rio::dobot_reply_error_id(text, id) && id == reply.error_id,
          "the streaming ErrorID reader agrees with the reply parser");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::size_t at = 0;
  for (; at + rio::kDobotPacketSize <= size; at += rio::kDobotPacketSize) check_packet(data + at);
  check_reply({reinterpret_cast<const char*>(data) + at, size - at});
  int id = 0;
  rio::dobot_reply_error_id({reinterpret_cast<const char*>(data), size}, id);
  return 0;
}

// libFuzzer target: the RTDE packages of a Universal Robots controller as the driver reads them.
// The first byte is the length n of a recipe setup reply (the next n bytes), parsed for the
// driver's output recipe and for its input recipe; the rest is the byte stream of RTDE
// packages that follows. A setup reply is refused only with a RobotError(protocol); an
// accepted recipe has the reply's id and the requested names and types. The
// stream frames into packages (next_rtde_package(): complete ones of their size field's
// length, the framing stops at a size field below 3 or at a package that is not all there);
// each data package, in a buffer of exactly its size, is decoded with the output recipe
// (decode_ur_output(): decoded only for the recipe's id and size, the fields the bytes at the
// recipe's offsets), each text message's message lies inside its payload. So that every
// recipe the parser accepts meets a package it would decode, the stream's first bytes are also
// decoded as a data package of that recipe's id and size (zero-padded).

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "fuzz_support.hpp"
#include "settle/robot_io/fault.hpp"
#include "settle/robot_io/ur.hpp"

namespace {

namespace rio = settle::robot_io;
using settle::fuzz::require;

std::optional<rio::RtdeRecipe> parse(std::span<const std::uint8_t> reply,
                                     const rio::RtdeRecipe& requested) {
  try {
    rio::RtdeRecipe r = rio::parse_rtde_setup_reply(reply, requested, "fuzz");
    require(r.id == reply[0], "the recipe has the reply's id");
    require(r.names == requested.names, "the recipe has the requested names");
    require(r.types == requested.types, "the recipe has the requested types");
    std::size_t size = 0;
    for (rio::RtdeFieldType t : r.types) {
      require(rio::rtde_field_size(t) > 0, "every type has a size");
      size += rio::rtde_field_size(t);
    }
    require(r.data_size() == size, "the data size is the sum of the field sizes");
    return r;
  } catch (const rio::RobotError& e) {
    require(e.kind() == rio::FaultKind::protocol, "a setup reply is refused as a protocol error");
    return std::nullopt;
  }
}

bool same_bits(double a, double b) {
  return std::memcmp(&a, &b, sizeof a) == 0;
}

void check_data(const rio::RtdeRecipe& recipe, std::span<const std::uint8_t> package) {
  // A copy of exactly the package's size: a read past it is a heap overflow ASan reports.
  const std::vector<std::uint8_t> payload(package.begin(), package.end());
  rio::RobotState s;
  const rio::RtdeData result = rio::decode_ur_output(recipe.id, payload, s);
  const bool ours = !payload.empty() && payload[0] == recipe.id;
  if (!ours) {
    require(result == rio::RtdeData::other_recipe, "another recipe's package is not read");
    return;
  }
  if (payload.size() - 1 != recipe.data_size()) {
    require(result == rio::RtdeData::wrong_size, "a package of the wrong size is not read");
    return;
  }
  require(result == rio::RtdeData::decoded, "a package of the recipe's id and size is read");
  const std::vector<std::size_t> at = recipe.offsets();
  const std::uint8_t* d = payload.data() + 1;
  require(same_bits(s.controller_time_s, rio::get_be_double(d + at[0])), "timestamp read");
  for (std::size_t j = 0; j < rio::kJointCount; ++j) {
    require(same_bits(s.target_q_rad[j], rio::get_be_double(d + at[1] + 8 * j)), "target_q read");
    require(same_bits(s.actual_q_rad[j], rio::get_be_double(d + at[2] + 8 * j)), "actual_q read");
  }
  require(s.robot_mode == static_cast<std::int32_t>(rio::get_be32(d + at[3])), "robot_mode read");
  require(s.safety_mode == static_cast<std::int32_t>(rio::get_be32(d + at[4])), "safety_mode read");
  require(s.program_state == static_cast<int>(rio::get_be32(d + at[5])), "runtime_state read");
  require(same_bits(s.speed_scaling, rio::get_be_double(d + at[6])), "speed fraction read");
  for (std::size_t a = 0; a < 3; ++a)
    require(same_bits(s.tool_acc[a], rio::get_be_double(d + at[7] + 8 * a)), "accelerometer read");
  require(s.echo == static_cast<std::int32_t>(rio::get_be32(d + at[8])), "echo register read");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::size_t n = std::min<std::size_t>(data[0], size - 1);
  const std::span<const std::uint8_t> reply(data + 1, n);
  std::optional<rio::RtdeRecipe> output;
  if (!reply.empty()) {
    output = parse(reply, rio::ur_output_recipe(rio::UrRegisters{}));
    parse(reply, rio::ur_input_recipe(rio::UrRegisters{}));
  }
  std::span<const std::uint8_t> stream(data + 1 + n, size - 1 - n);
  if (output) {
    std::vector<std::uint8_t> package(1 + output->data_size(), 0);
    package[0] = output->id;
    std::copy_n(stream.begin(), std::min(stream.size(), package.size() - 1), package.begin() + 1);
    check_data(*output, package);
  }
  while (true) {
    rio::RtdePackage p;
    const rio::RtdeFraming framing = rio::next_rtde_package(stream, p);
    if (framing == rio::RtdeFraming::incomplete) {
      require(stream.size() < rio::kRtdeHeaderSize || stream.size() < rio::get_be16(stream.data()),
              "a package is incomplete only when fewer bytes than it needs are there");
      break;
    }
    if (framing == rio::RtdeFraming::malformed) {
      require(rio::get_be16(stream.data()) < rio::kRtdeHeaderSize,
              "a package is malformed only for a size field below 3");
      break;
    }
    require(p.size == rio::get_be16(stream.data()) && p.size <= stream.size(),
            "a package takes its size field's bytes");
    require(p.payload.data() == stream.data() + rio::kRtdeHeaderSize &&
                p.payload.size() == p.size - rio::kRtdeHeaderSize,
            "the payload follows the header");
    require(static_cast<std::uint8_t>(p.type) == stream[2], "the type is the third byte");
    if (p.type == rio::RtdeType::data_package && output) check_data(*output, p.payload);
    if (p.type == rio::RtdeType::text_message) {
      const std::string_view text = rio::rtde_text_message(p.payload);
      require(text.empty() ||
                  (reinterpret_cast<const std::uint8_t*>(text.data()) == p.payload.data() + 1 &&
                   text.size() < p.payload.size()),
              "a text message lies inside its payload");
    }
    stream = stream.subspan(p.size);
  }
  return 0;
}

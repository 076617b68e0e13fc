// CAN frames into the register image, as the CAN bridge's receiver takes
// them: the frame id finds its definition in the contract's CAN map, an rx
// frame goes through write_frame (decode, range checks, one atomic write);
// then every tx frame is encoded from the image, as the publisher half does.
// Input: records of 14 bytes (id 4, flags 1 (bit 0 extended), dlc 1, data 8).
// Property: a write that is refused changes nothing in the holding block.
#include "fuzz_common.hpp"
#include "tdh/plc/can_codec.hpp"
#include "tdh/plc/can_map.hpp"

#include <algorithm>
#include <cstring>

using namespace tdh;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const auto can_map = plc::load_can_map(fuzz::source_file("config/register_map.yaml"), fuzz::product_map());
  plc::RegisterImage image(fuzz::product_map());
  for (std::size_t off = 0; off + 14 <= size && off < 14 * 64; off += 14) {
    std::uint32_t id = 0;
    std::memcpy(&id, data + off, 4);
    const bool extended = (data[off + 4] & 1) != 0;
    id &= extended ? 0x1FFFFFFFu : 0x7FFu;
    plc::CanPayload p;
    p.dlc = data[off + 5];
    std::copy(data + off + 6, data + off + 14, p.data.begin());
    const plc::CanFrameDef* f = can_map->find_id(id, extended);
    if (f == nullptr) continue;
    (void)plc::decode_frame(*f, p);
    if (f->direction != plc::CanDirection::rx) continue;
    const auto before = image.holding();
    const plc::WriteResult w = plc::write_frame(*f, p, image, 0);
    if (!w.ok()) {
      const auto after = image.holding();
      if (!std::equal(after->words().begin(), after->words().end(), before->words().begin())) {
        fuzz::violated("a refused CAN frame changed the holding block");
      }
    }
  }
  const auto input = image.input();
  for (const auto& f : can_map->frames()) {
    if (f.direction == plc::CanDirection::tx) (void)plc::encode_frame(f, *input);
  }
  return 0;
}

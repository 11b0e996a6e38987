// gridwalk firmware: the link's frames (docs/protocol.md). A byte-fed parser that finds frames among the
// text of the serial line (a frame begins with GWL_SOF, which printable text never contains), the encoder,
// and the hash of the robot tables that HELLO reports. Plain C++, shared by the UNO and the host tests.
#ifndef GW_LINK_H
#define GW_LINK_H

#include <stdint.h>

#include "gw_link_proto.h"

enum GwlFeed {
  GWL_TEXT = 0,   // not part of a frame: the byte belongs to the line reader
  GWL_HELD = 1,   // taken into a frame being received
  GWL_FRAME = 2,  // a frame with a good CRC is complete: seq, type, len, payload
};

class GwlParser {
 public:
  GwlParser() : n_(0) {}
  uint8_t feed(uint8_t b);
  bool busy() const { return n_ > 0; }
  void reset() { n_ = 0; }
  uint8_t seq, type, len;
  uint8_t payload[GWL_MAX_PAYLOAD];
  uint16_t bad;  // frames refused (length or CRC), for status

 private:
  uint8_t check();
  bool good_at(uint8_t k) const;
  uint8_t buf_[GWL_MAX_PAYLOAD + GWL_FRAME_OVERHEAD];
  uint8_t n_;
};

// Encodes a frame into out (at least len + GWL_FRAME_OVERHEAD bytes); returns its length.
uint8_t gwl_encode(uint8_t *out, uint8_t seq, uint8_t type, const uint8_t *payload, uint8_t len);

// FNV-1a 32 over the robot tables of gw_profile.h as the firmware holds them (gridwalk.link.tables computes
// the same from the profile): a plan made for other tables is refused.
uint32_t gwl_tables_hash();

static inline void gwl_put16(uint8_t *p, uint16_t v) { p[0] = (uint8_t)v; p[1] = (uint8_t)(v >> 8); }
static inline void gwl_put32(uint8_t *p, uint32_t v) { gwl_put16(p, (uint16_t)v); gwl_put16(p + 2, (uint16_t)(v >> 16)); }
static inline uint16_t gwl_get16(const uint8_t *p) { return (uint16_t)(p[0] | ((uint16_t)p[1] << 8)); }
static inline uint32_t gwl_get32(const uint8_t *p) { return (uint32_t)gwl_get16(p) | ((uint32_t)gwl_get16(p + 2) << 16); }

#endif

// gridwalk firmware: the serial console. See gw_console.h.
#include "gw_console.h"

#include <string.h>

#ifdef __AVR__
static const char *read_name(const GwCommand *c) { return (const char *)pgm_read_word(&c->name); }
static GwCommandFn read_fn(const GwCommand *c) { return (GwCommandFn)pgm_read_word(&c->fn); }
static int name_cmp(const char *word, uint8_t len, const char *flash_name) {
  return (strlen_P(flash_name) == len) ? strncmp_P(word, flash_name, len) : 1;
}
#else
static const char *read_name(const GwCommand *c) { return c->name; }
static GwCommandFn read_fn(const GwCommand *c) { return c->fn; }
static int name_cmp(const char *word, uint8_t len, const char *name) {
  return (strlen(name) == len) ? strncmp(word, name, len) : 1;
}
#endif

bool GwLineReader::feed(uint8_t c) {
  if (c == '\r' || c == '\n') {
    const bool complete = !overflow_ && len_ > 0;
    if (overflow_) dropped_++;
    buf_[complete ? len_ : 0] = 0;
    len_ = 0;
    overflow_ = false;
    return complete;
  }
  if (c < 0x20 || c >= 0x7F) return false;  // NUL, other control bytes and non-ASCII are ignored
  if (overflow_) return false;
  if (len_ >= GW_LINE_MAX - 1) {  // too long: drop the whole line
    overflow_ = true;
    len_ = 0;
    buf_[0] = 0;
    return false;
  }
  buf_[len_++] = (char)c;
  buf_[len_] = 0;
  return false;
}

uint8_t gw_console_dispatch(const GwCommand *table, uint8_t n, const char *line, void *ctx) {
  while (*line == ' ') line++;
  uint8_t len = 0;
  while (line[len] && line[len] != ' ') len++;
  if (len == 0) return GW_CONSOLE_EMPTY;
  const char *arg = line + len;
  while (*arg == ' ') arg++;
  for (uint8_t i = 0; i < n; i++) {
    if (name_cmp(line, len, read_name(&table[i])) == 0) {
      read_fn(&table[i])(arg, ctx);
      return GW_CONSOLE_RAN;
    }
  }
  return GW_CONSOLE_UNKNOWN;
}

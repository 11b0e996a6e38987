// gridwalk firmware: the serial console. A bounded line reader and a table of commands.
// Plain C++ (no Arduino): the UNO feeds it the bytes of Serial, the host tests feed it strings.
//
// Lines end with CR, LF or both; a line longer than GW_LINE_MAX - 1 bytes is dropped whole (never
// truncated into another command), NUL and other control bytes are ignored, so binary noise on the line
// cannot overflow the buffer or smuggle a command. A command is the line's first word; the rest (after
// spaces) is its argument text. Adding a command is one entry in a table:
//
//   static void cmd_stop(const char *arg, void *ctx);
//   static const char kStop[] GW_CONSOLE_PROGMEM = "stop";
//   static const GwCommand kCommands[] GW_CONSOLE_PROGMEM = {{kStop, cmd_stop}, ...};
//   gw_console_dispatch(kCommands, sizeof kCommands / sizeof kCommands[0], reader.line(), ctx);
#ifndef GW_CONSOLE_H
#define GW_CONSOLE_H

#include <stdint.h>

#ifdef __AVR__
#include <avr/pgmspace.h>
#define GW_CONSOLE_PROGMEM PROGMEM
#else
#define GW_CONSOLE_PROGMEM
#endif

#ifndef GW_LINE_MAX
#define GW_LINE_MAX 48  // bytes of a line, including its terminating NUL
#endif

class GwLineReader {
 public:
  GwLineReader() : len_(0), overflow_(false), dropped_(0) { buf_[0] = 0; }
  // Feeds one received byte; true when a complete, non-empty line is ready in line() (valid until the next
  // feed). Bytes of an overlong line are discarded up to its end.
  bool feed(uint8_t c);
  const char *line() const { return buf_; }
  // Overlong lines dropped so far (for diagnostics).
  uint16_t dropped() const { return dropped_; }
  void clear() { len_ = 0; overflow_ = false; buf_[0] = 0; }

 private:
  char buf_[GW_LINE_MAX];
  uint8_t len_;
  bool overflow_;
  uint16_t dropped_;
};

typedef void (*GwCommandFn)(const char *arg, void *ctx);

// One console command: its name (a flash string on the UNO) and its handler.
struct GwCommand {
  const char *name;
  GwCommandFn fn;
};

enum GwConsoleResult { GW_CONSOLE_RAN = 0, GW_CONSOLE_UNKNOWN = 1, GW_CONSOLE_EMPTY = 2 };

// Runs the command of `line` from `table` (n entries, in flash on the UNO). Returns GW_CONSOLE_RAN,
// GW_CONSOLE_UNKNOWN (no such command) or GW_CONSOLE_EMPTY (a blank line).
uint8_t gw_console_dispatch(const GwCommand *table, uint8_t n, const char *line, void *ctx);

#endif

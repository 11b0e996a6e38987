// gridwalk: the link's frame parser and the EEPROM store on the host (g++), for the golden-vector tests.
// Reads commands from stdin, one per line, and answers one line each:
//   feed HEX                 bytes into the parser: "frame SEQ TYPE PAYLOADHEX" per frame found, then "ok"
//   encode SEQ TYPE HEX      "HEX" of the encoded frame
//   hash                     the robot tables hash (hex)
//   boot                     gws_begin(): "boot ERR"
//   plan                     "plan SOURCE N CRC ID CALLS"  (CRC, ID hex)
//   progress                 "progress POS RUN"
//   save POS RUN             records progress
//   begin ID N CRC           "r REASON" (0 = accepted)
//   chunk OFF HEXWORDS       "r REASON DETAIL"
//   end                      "r REASON DETAIL"
//   load HEX1024 / dump      the whole EEPROM image
//   poke ADDR VALUE          one EEPROM byte
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "gw_link.h"
#include "gw_store.h"

static int unhex(const char *s, uint8_t *out, int max) {
  int n = 0;
  while (s[0] && s[1] && n < max) {
    unsigned v;
    if (sscanf(s, "%2x", &v) != 1) break;
    out[n++] = (uint8_t)v;
    s += 2;
  }
  return n;
}

static void hex(const uint8_t *p, int n) {
  for (int i = 0; i < n; i++) printf("%02x", p[i]);
}

int main() {
  static char line[8192];
  static uint8_t buf[4096];
  GwlParser parser;
  while (fgets(line, sizeof line, stdin)) {
    line[strcspn(line, "\r\n")] = 0;
    char *arg = strchr(line, ' ');
    if (arg) *arg++ = 0;
    else arg = line + strlen(line);
    if (!strcmp(line, "feed")) {
      const int n = unhex(arg, buf, sizeof buf);
      for (int i = 0; i < n; i++) {
        if (parser.feed(buf[i]) == GWL_FRAME) {
          printf("frame %u %u ", parser.seq, parser.type);
          hex(parser.payload, parser.len);
          printf("\n");
        }
      }
      printf("ok %u\n", parser.bad);
    } else if (!strcmp(line, "encode")) {
      unsigned seq, type;
      char h[256] = "";
      sscanf(arg, "%u %u %255s", &seq, &type, h);
      uint8_t p[GWL_MAX_PAYLOAD], out[GWL_MAX_PAYLOAD + GWL_FRAME_OVERHEAD];
      const int n = unhex(h, p, GWL_MAX_PAYLOAD);
      hex(out, gwl_encode(out, (uint8_t)seq, (uint8_t)type, p, (uint8_t)n));
      printf("\n");
    } else if (!strcmp(line, "hash")) {
      printf("%08lx\n", (unsigned long)gwl_tables_hash());
    } else if (!strcmp(line, "boot")) {
      printf("boot %u\n", gws_begin());
    } else if (!strcmp(line, "plan")) {
      const GwPlanInfo &p = gws_plan();
      printf("plan %u %u %04x %08lx %u\n", p.source, p.n_steps, p.crc, (unsigned long)p.plan_id, p.total_calls);
    } else if (!strcmp(line, "progress")) {
      printf("progress %u %u\n", gws_progress().pos, gws_progress().run_id);
    } else if (!strcmp(line, "save")) {
      unsigned pos, run;
      sscanf(arg, "%u %u", &pos, &run);
      gws_save((uint16_t)pos, (uint16_t)run);
      printf("ok\n");
    } else if (!strcmp(line, "begin")) {
      unsigned long id;
      unsigned n, crc;
      sscanf(arg, "%lx %u %x", &id, &n, &crc);
      printf("r %u\n", gws_upload_begin((uint32_t)id, (uint16_t)n, (uint16_t)crc));
    } else if (!strcmp(line, "chunk")) {
      unsigned off;
      char h[4096] = "";
      sscanf(arg, "%u %4095s", &off, h);
      const int n = unhex(h, buf, sizeof buf);
      uint16_t detail = 0;
      const uint8_t r = gws_upload_chunk((uint16_t)off, buf, (uint8_t)(n / 2), &detail);
      printf("r %u %u\n", r, detail);
    } else if (!strcmp(line, "end")) {
      uint16_t detail = 0;
      const uint8_t r = gws_upload_end(&detail);
      printf("r %u %u\n", r, detail);
    } else if (!strcmp(line, "load")) {
      unhex(arg, gws_host_eeprom, GWL_EE_SIZE);
      printf("ok\n");
    } else if (!strcmp(line, "dump")) {
      hex(gws_host_eeprom, GWL_EE_SIZE);
      printf("\n");
    } else if (!strcmp(line, "poke")) {
      unsigned a, v;
      sscanf(arg, "%u %u", &a, &v);
      if (a < GWL_EE_SIZE) gws_host_eeprom[a] = (uint8_t)v;
      printf("ok\n");
    } else {
      printf("? %s\n", line);
    }
    fflush(stdout);
  }
  return 0;
}

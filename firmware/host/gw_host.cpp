// gridwalk: the firmware's motion core and plan runner on the host (g++), for the golden-vector tests.
//
//   gw_host info                 neutral counts, tick, gait move counts
//   gw_host ik                   stdin: lines of 12 feet offsets (x0..x3 y0..y3 z0..z3, mm);
//                                stdout: "deg d0..d11 counts c0..c11" per line
//   gw_host gait CODE [COUNT]    the pose stream of COUNT calls of gait CODE from neutral: "t c0..c11"
//   gw_host plan [MILLIS_START [STOP_AT]]  the whole plan as the UNO runs it, on a fake millis() clock that
//                                starts at MILLIS_START (default 0; try 4294967000 for the wrap-around): "t c0..c11"
//                                per pose (t = plan ms), "# step i/n <primitive> x<count>" per step; a stop asked
//                                for at plan time STOP_AT ms ends it with "# stopped"
//   gw_host ramp D0..D11 T       the rate-limited move from servo degrees D to neutral asked to take T ms
//   gw_host jog J TENTHS         the line mode's jog of joint J by TENTHS/10 deg: "jog <ok|clamped|outside>
//                                <tenths taken> <name> allowed LO HI counts c0..c11" (the jogged neutral pose)
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "gw_motion.h"
#include "gw_robot.h"
#include "gw_runner.h"
#include "gw_session.h"  // GW_RUN_STOPPED

class HostIo : public GwRunnerIo {
 public:
  explicit HostIo(uint32_t millis_start, uint32_t stop_at = 0xFFFFFFFFUL)
      : now_(millis_start), start_(millis_start), stop_at_(stop_at) {}
  void wait_until(uint32_t t_rel) {
    // millis() advances one ms at a time, wrapping like the AVR's 32-bit counter
    while (!gw_reached(now_, start_, t_rel)) now_++;
  }
  uint8_t write_pose(const uint16_t counts[GW_NJ]) {
    if (gw_elapsed(now_, start_) >= stop_at_) return GW_RUN_STOPPED;  // as the UNO: the tick is not written
    printf("%lu", (unsigned long)gw_elapsed(now_, start_));
    for (int j = 0; j < GW_NJ; j++) printf(" %u", counts[j]);
    printf("\n");
    return 0;
  }
  void log_step(uint16_t i, uint16_t n, uint8_t prim, uint16_t count) {
    printf("# step %u/%u %s x%u\n", i, n, GWR_PRIM_NAME(prim), count);
  }

 private:
  uint32_t now_, start_, stop_at_;
};

static int cmd_info() {
  float deg[GW_NJ];
  uint16_t c[GW_NJ];
  gw_neutral_deg(deg);
  gw_pose_counts(deg, c);
  printf("tick_ms %u\nneutral", (unsigned)GW_TICK_MS);
  for (int j = 0; j < GW_NJ; j++) printf(" %u", c[j]);
  printf("\n");
  for (uint8_t g = 0; g <= GW_PRIM_COUNT; g++) printf("gait %u %s moves %u\n", g, GWR_PRIM_NAME(g), gw_gait_len(g));
  printf("plan_len %u\n", gw_plan_len());
  return 0;
}

static int cmd_ik() {
  GwFeet off;
  while (1) {
    for (int r = 0; r < 3; r++)
      for (int l = 0; l < 4; l++)
        if (scanf("%f", &off[r][l]) != 1) return 0;
    float deg[GW_NJ];
    uint16_t c[GW_NJ];
    gw_ik_deg(off, deg);
    gw_pose_counts(deg, c);
    printf("deg");
    for (int j = 0; j < GW_NJ; j++) printf(" %.5f", deg[j]);
    printf(" counts");
    for (int j = 0; j < GW_NJ; j++) printf(" %u", c[j]);
    printf("\n");
  }
}

static int cmd_gait(int code, int count) {
  if (code < 0 || code > GW_PRIM_COUNT) {
    fprintf(stderr, "gw_host: gait code %d out of range\n", code);
    return 2;
  }
  HostIo io(0);
  GwMover mv;
  float neutral[GW_NJ];
  uint16_t c[GW_NJ];
  gw_neutral_deg(neutral);
  gw_pose_counts(neutral, c);
  mv.reset(neutral, 0);
  io.write_pose(c);
  for (int i = 0; i < count; i++) gw_gait_call(io, mv, (uint8_t)code);
  return 0;
}

int main(int argc, char **argv) {
  if (argc < 2) {
    fprintf(stderr, "usage: gw_host info | ik | gait CODE [COUNT] | plan [MILLIS_START]\n");
    return 2;
  }
  if (!strcmp(argv[1], "info")) return cmd_info();
  if (!strcmp(argv[1], "ik")) return cmd_ik();
  if (!strcmp(argv[1], "gait") && argc >= 3) return cmd_gait(atoi(argv[2]), argc >= 4 ? atoi(argv[3]) : 1);
  if (!strcmp(argv[1], "plan")) {
    HostIo io(argc >= 3 ? (uint32_t)strtoul(argv[2], 0, 0) : 0,
              argc >= 4 ? (uint32_t)strtoul(argv[3], 0, 0) : 0xFFFFFFFFUL);
    GwMover mv;
    const uint8_t err = gw_run_plan(io, mv);
    if (err == GW_RUN_STOPPED) {
      printf("# stopped\n");
      return 0;
    }
    printf("# %s\n", err ? "error" : "done");
    return err ? 1 : 0;
  }
  if (!strcmp(argv[1], "ramp") && argc >= 15) {
    HostIo io(0);
    GwMover mv;
    float from[GW_NJ], neutral[GW_NJ];
    for (int j = 0; j < GW_NJ; j++) from[j] = (float)atof(argv[2 + j]);
    gw_neutral_deg(neutral);
    mv.reset(from, 0);
    const uint8_t err = mv.move(io, neutral, (uint16_t)atoi(argv[14]));
    return err ? 1 : 0;
  }
  if (!strcmp(argv[1], "jog") && argc >= 4) {
    const int j = atoi(argv[2]);
    if (j < 0 || j >= GW_NJ) return 2;
    int16_t jog[GW_NJ] = {0}, t = (int16_t)atoi(argv[3]), allowed[2];
    const uint8_t r = gw_jog_limit((uint8_t)j, &t, allowed);
    if (r != GW_JOG_OUTSIDE) jog[j] = t;
    float deg[GW_NJ];
    uint16_t c[GW_NJ];
    gw_jog_pose(jog, deg);
    gw_pose_counts(deg, c);
    printf("jog %s %d %s allowed %d %d counts", r == GW_JOG_OK ? "ok" : (r == GW_JOG_CLAMPED ? "clamped" : "outside"),
           t, GWR_SERVO_NAME(j), allowed[0], allowed[1]);
    for (int k = 0; k < GW_NJ; k++) printf(" %u", c[k]);
    printf("\n");
    return 0;
  }
  fprintf(stderr, "gw_host: unknown command %s\n", argv[1]);
  return 2;
}

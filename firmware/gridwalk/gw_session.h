// gridwalk firmware: the robot's side of the link. Runs the active plan (gw_store) call by call, saves the
// progress after every finished call, answers frames (gw_link) and line-mode commands, and stops, pauses and
// resumes on request. The board (gridwalk.ino) gives it the servo output and feeds it the serial bytes.
#ifndef GW_SESSION_H
#define GW_SESSION_H

#include <stdint.h>

#include "gw_runner.h"

// A pose write that returns this instead of writing: `stop` was asked (the current tick is the last one).
#define GW_RUN_STOPPED 0x7E

// The plan clock: ms of millis() at plan time 0 (the board's wait_until measures from it).
extern uint32_t gw_plan_t0;
// The board: called after every pose it wrote (the session remembers the pose held), and on a servo-bus
// failure (does not return).
void gw_session_pose_written(const uint16_t counts[GW_NJ]);
void gw_board_fault(uint8_t err);

// Called once from setup() with the robot standing in neutral; power_on: the board came up from power-off
// (only then may the start delay start the plan on its own). Prints "ready" and the state.
void gw_session_begin(GwRunnerIo &io, GwMover &mv, bool power_on);
// Called from loop(): walks the next call when walking, else waits for input.
void gw_session_loop();
// Called while waiting for a servo tick: reads the serial line (frames and lines) and answers.
void gw_session_service();
// True when `stop` was asked: the board's pose write returns GW_RUN_STOPPED then.
bool gw_session_stop_asked();
// One line of the line mode (without its end of line; the command may split it in place). Returns false if it
// is not a command of the link.
bool gw_session_line(char *line);

#endif

// gridwalk firmware: code-size options, included first by the sketch's .cpp files (in the source, so the
// Makefile build and the Arduino IDE's, which takes no flags from a sketch, compile the same code). GCC's loop
// optimisations (tree loop passes, invariant motion) and global common-subexpression elimination trade flash for
// speed the UNO does not need here (a 20 ms tick is 320 000 cycles): without them the paper run's firmware is
// 238 B smaller; what the code computes does not change. Not in gridwalk.ino:
// the IDE rewrites that file (prototypes, #line) and its build would then differ from the Makefile's.
#ifndef GW_SIZE_H
#define GW_SIZE_H
#if defined(__AVR__)
#pragma GCC optimize("no-tree-loop-optimize", "no-move-loop-invariants", "no-gcse")
#endif
#endif

// SIGINT / SIGTERM handling for long runs: the first signal asks the loop to finish its step, write a
// checkpoint and exit cleanly; a second one restores the default action (immediate stop).
#pragma once

namespace sw {

/// Install the handlers (idempotent).
void install_stop_handlers();
/// True once SIGINT or SIGTERM arrived.
bool stop_requested();
/// For tests and for resetting between runs in one process.
void reset_stop_request();
/// The signal that asked to stop (0 if none).
int stop_signal();

}  // namespace sw

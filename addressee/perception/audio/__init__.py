"""Audio: sound → when someone speaks and where from (docs/speakers.md). `track` reads a recording's sound
at the project's 16 kHz; `vad` scores each frame for speech and `segmenter` turns the scores into
stretches, `voice` runs the two on a stream; `microphones` is the robot's geometry (its microphones, and
the camera's columns as azimuths) and `direction` finds where a stretch came from."""

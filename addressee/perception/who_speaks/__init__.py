"""Who speaks when, from sound and sight together (docs/speakers.md): `plan` decides which cues run for a
recording, `bearings` places the people of a frame on the sound's azimuths, `tracker` (`SpeechTracker`)
fuses voice activity, direction and mouths into named stretches, `found` is what it hands on."""

# speech=auto: who speaks when, found from the recording itself (addressee/perception/who_speaks/tracker.py,
# docs/speakers.md): voice activity says *when*; the sound's direction and the people's mouths say *who*,
# each cue where the recording has it (cues: auto). Read by `python -m addressee.speakers` and by
# `python -m addressee.estimate` when it is given neither utterances= nor speaker= (speech found inline).
cues: auto  # auto: direction where the audio has ≥ 2 channels and a microphone geometry, the mouth besides
            # (and alone without audio) | sound: direction only | sight: the mouth only | both: direction and mouth
audio: null  # null: the video's own audio track | a WAV file recorded with it | (estimate, live) mic:<device index>
decide_ms: 160  # after voice activity is confirmed, evidence gathered this much longer before naming the speaker
split_turns: true  # a named stretch is split where another person takes over without a pause (docs/speakers.md)
voice:  # voice activity (addressee/perception/audio/voice.py); Silero's own defaults
  backend: silero  # silero: Silero VAD's ONNX model (silero-vad package) on ONNX Runtime | webrtc: WebRTC VAD
  onset: 0.5  # speech starts when a frame's speech probability reaches this
  offset: 0.35  # and ends when it falls below this (hysteresis)
  min_speech_ms: 250  # shorter speech is dropped
  min_silence_ms: 100  # a shorter silence does not end speech
  pad_ms: 30  # each found stretch widened by this much on both sides
  webrtc_mode: 2  # (webrtc) aggressiveness 0–3
  threads: 1  # ONNX Runtime threads for Silero
direction:  # the sound's direction (addressee/perception/audio/direction.py)
  microphones: null  # null: the recording's recording.json, else no direction | stereo | nao | [[x, y, z], ...] metres
  camera_hfov_deg: null  # the camera's horizontal field of view; null: recording.json's, else the NAO's 60.97
  method: srp  # srp: SRP-PHAT (pyroomacoustics) | gcc-phat: GCC-PHAT over microphone pairs
  nfft: 512
  freq_low: 300  # Hz: the band the direction is found in
  freq_high: 3500
mouth:  # the mouth's motion (addressee/perception/vision/mouth_motion.py)
  backend: null  # facemesh: MediaPipe Face Mesh's lips | pixels: the mouth region's dark blob (no face model, for
                 # drawn faces such as the synthetic corpus's) | null: recording.json's, else facemesh
  threshold: null  # (mouth alone, no audio) the speaking score that starts speech; null: the backend's default

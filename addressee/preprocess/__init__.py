"""From a recorded corpus (video + addressee annotations + body poses) to the sequence store (method §3)."""

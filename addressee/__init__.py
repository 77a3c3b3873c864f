"""addressee: Addressee Estimation for social robots (IJCNN 2023 "To Whom are You Talking?", rebuilt)."""

__version__ = "0.1.0"

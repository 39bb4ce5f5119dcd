"""Video bitstreams shared by the cameras, the simulator and the logger (Annex B H.264, PyAV
encode/decode). No transport is imported here."""

"""Files on disk, in one place: atomic writes, the results store and its journal and lock,
state files, flow files, and ``sniff`` that tells them apart."""

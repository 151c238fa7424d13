"""How fullfield writes files so that nothing is lost or mixed, and reads HDF5 files it did not write.

- `atomic`: a file written beside its final name, then renamed; the checks before long work
  (a folder that can be written, an output that is new and no input);
- `fileset`: a run's files published together through a journal;
- `h5write`: HDF5 files built in memory and written with plain file I/O (a full disk is an
  ordinary error, not a crash);
- `disk_array`: record-long arrays on disk, chunk by chunk;
- `h5confine`: HDF5 files that name other files (external links, external storage, virtual
  datasets), followed only where the reader allows.

What belongs here: the mechanics of writing and opening files, whatever they hold.
"""

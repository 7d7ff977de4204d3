"""The guided identification trial on a device (``legswing identify``)."""

"""The converter's one exception: a message that names the file, line, column and element."""


class ConversionError(Exception):
    pass

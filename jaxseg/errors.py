"""The errors jaxseg raises on bad input: each names the problem in one line."""


class JaxsegError(ValueError):
    """Base class: a problem with the user's input, reported without a traceback by the CLI.

    A ``ValueError``, so code that expects bad values to raise one keeps working."""


class DataError(JaxsegError):
    """A data set or frame is missing, corrupt, or inconsistent."""


class ModelFileError(JaxsegError):
    """A model file is corrupt, of another format version, or not a jaxseg model."""


class UnknownObjectError(JaxsegError):
    """A candidate object has no entry in the model."""


class SettingError(JaxsegError):
    """A parameter or setting is not a number, out of its range, or unknown."""

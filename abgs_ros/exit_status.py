"""The exit statuses of every abgs command and node (README: bad input exits with 2)."""

FAILED = 1  # the run or command failed (a node, a file, a timeout)
BAD_INPUT = 2  # a parameter, name, file or argument is not acceptable; the message names it
INTERRUPTED = 130  # 128 + SIGINT

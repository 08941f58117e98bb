import os

# Keep the local Ray on 127.0.0.1: Ray otherwise advertises the machine's own interface
# address, and tests here talk to loopback only.  Read when ray is first imported.
os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")

"""What every integration test script shares: the verdict lines (ok: / FAIL:),
waiting for a TCP port on 127.0.0.1, stopping a process, and the TDH forward
kinematics the scripts check set-points and truth logs with."""
import math
import socket
import subprocess
import sys
import time


def fail(msg):
    print("FAIL:", msg)
    sys.exit(1)


def check(cond, msg):
    if not cond:
        fail(msg)
    print("ok:", msg)


def port_open(port, timeout=15.0):
    """Whether something accepts connections on 127.0.0.1:port within timeout."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                return True
        except OSError:
            time.sleep(0.05)
    return False


def stop(proc, timeout=5):
    """SIGTERM, then SIGKILL after timeout seconds."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def forward(theta1, d2, theta3, a3=1.0):
    """Gripper point (x0, y0) of the TDH chain, thesis eq. 2-1 (0T3 = A1 A2 A3)."""
    u = a3 * math.cos(theta3)
    v = d2 - a3 * math.sin(theta3)
    return (math.cos(theta1) * u - math.sin(theta1) * v, math.sin(theta1) * u + math.cos(theta1) * v)

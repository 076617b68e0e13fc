#!/bin/sh
# Runs inside the test VM: proves the kernel CAN stack and can-utils work
# before the project's own tests rely on them (a frame sent with cansend on
# vcan0 is seen by candump with the same ID and payload).
set -e
candump -L -n 1 -T 3000 vcan0 >/tmp/smoke_dump.txt &
dump=$!
sleep 0.3
cansend vcan0 123#DEADBEEF
wait $dump
cat /tmp/smoke_dump.txt
grep -q ' vcan0 123#DEADBEEF$' /tmp/smoke_dump.txt

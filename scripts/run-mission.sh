#!/usr/bin/env bash
# Launches one cbba-agent process per agent of a scenario and reports.
# NOT BUILT YET: the agent loop and the report land with issues 4 and 5.
echo "run-mission.sh: not built yet (the agent process and mission report are issues 4 and 5)" >&2
exit 1

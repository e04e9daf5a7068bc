#!/usr/bin/env bash
# A throwaway PostgreSQL server for the tests, no system service: initdb
# into a temporary folder, the server on a free port of 127.0.0.1 (and a
# Unix socket in that folder), trust authentication for the user `silc`.
# As root, initdb and the server run as the `postgres` user (initdb refuses
# root), or as a user `silc-pg` created for it.
#
#   source scripts/pg.sh
#   pg_start            # sets SILC_PG_URL=postgres://silc@127.0.0.1:PORT
#   pg_stop_server      # stop it (the data stays: pg_start_again restarts it)
#   pg_start_again
#   pg_stop             # stop it and remove the folder
#
# Run as a script: `bash scripts/pg.sh CMD…` starts one, runs CMD with
# SILC_PG_URL set, and removes it afterwards.

PG_BIN="${PG_BIN:-$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -1)}"

pg_as() {
  if [ "$(id -u)" -eq 0 ]; then
    su -s /bin/sh "$PG_USER" -c "$*"
  else
    sh -c "$*"
  fi
}

pg_start() {
  if [ -z "$PG_BIN" ] || [ ! -x "$PG_BIN/initdb" ]; then
    echo "pg.sh: no PostgreSQL binaries (install postgresql)" >&2
    return 1
  fi
  PG_USER="$(id -un)"
  if [ "$(id -u)" -eq 0 ]; then
    if id postgres >/dev/null 2>&1; then
      PG_USER=postgres
    else
      id silc-pg >/dev/null 2>&1 || useradd --system --no-create-home silc-pg
      PG_USER=silc-pg
    fi
  fi
  PG_DIR="$(mktemp -d /tmp/silc-pg.XXXXXX)"
  chmod 755 "$PG_DIR"
  [ "$(id -u)" -eq 0 ] && chown "$PG_USER" "$PG_DIR"
  PG_PORT="$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')"
  pg_as "'$PG_BIN/initdb' -D '$PG_DIR/data' -U silc -A trust --no-sync -E UTF8 --locale=C.UTF-8" >"$PG_DIR/initdb.log" 2>&1 \
    || { cat "$PG_DIR/initdb.log" >&2; return 1; }
  pg_start_again
  export SILC_PG_URL="postgres://silc@127.0.0.1:$PG_PORT"
  export PG_DIR PG_PORT PG_USER PG_BIN
}

pg_start_again() {
  pg_as "'$PG_BIN/pg_ctl' -D '$PG_DIR/data' -l '$PG_DIR/server.log' -w -t 60 \
    -o \"-p $PG_PORT -k $PG_DIR -c listen_addresses=127.0.0.1 -c max_connections=200\" start" >/dev/null \
    || { cat "$PG_DIR/server.log" >&2; return 1; }
}

pg_stop_server() {
  pg_as "'$PG_BIN/pg_ctl' -D '$PG_DIR/data' -w -m fast stop" >/dev/null
}

pg_stop() {
  [ -n "${PG_DIR:-}" ] || return 0
  pg_stop_server 2>/dev/null || true
  rm -rf "$PG_DIR"
  unset PG_DIR SILC_PG_URL
}

if [ "${BASH_SOURCE[0]}" = "$0" ]; then
  set -euo pipefail
  case "${1:-}" in
    # The server started by a pg_start above this process (PG_DIR, PG_PORT,
    # PG_USER exported): stopped, or started again (the fleet test stops
    # the database for a while).
    --stop-server) pg_stop_server ;;
    --start-server) pg_start_again ;;
    *)
      pg_start
      trap pg_stop EXIT
      "$@"
      ;;
  esac
fi

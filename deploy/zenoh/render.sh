#!/bin/sh
# Render a deploy/zenoh template into a private config (mode 0600) next to the keys.
#
#   deploy/zenoh/render.sh TEMPLATE OUT [IDENTITY]
#
# IDENTITY (vehicle, surface, logger): fills in @PASSWORD@ from $KEYS/IDENTITY.secret and
# writes $KEYS/IDENTITY.dict ("IDENTITY:password", the identity's own line for peer links).
# Environment: KEYS (default /etc/seapick/keys, made by `seapick keys init`), TETHER (the
# vehicle's tether address, default 192.168.2.2).
set -eu
[ $# -ge 2 ] || { echo "usage: $0 TEMPLATE OUT [IDENTITY]" >&2; exit 2; }
template=$1 out=$2 identity=${3:-}
keys=${KEYS:-/etc/seapick/keys}
tether=${TETHER:-192.168.2.2}
[ -r "$template" ] || { echo "$0: cannot read template $template" >&2; exit 2; }
umask 077
password=
if [ -n "$identity" ]; then
    secret="$keys/$identity.secret"
    [ -r "$secret" ] || { echo "$0: $secret missing (seapick keys init)" >&2; exit 2; }
    password=$(tr -d '\n' < "$secret")
    printf '%s:%s\n' "$identity" "$password" > "$keys/$identity.dict"
    chmod 600 "$keys/$identity.dict"
fi
# passwords from `seapick keys init` are URL-safe base64: no sed metacharacters
sed -e "s|/etc/seapick/keys|$keys|g" -e "s|192\.168\.2\.2|$tether|g" \
    -e "s|@PASSWORD@|$password|g" "$template" > "$out"
chmod 600 "$out"
echo "wrote $out"

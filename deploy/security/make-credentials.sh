#!/usr/bin/env bash
# DDS Security credentials for octcal (docs/security.md), made with Debian's openssl:
#
#   make-credentials.sh init [DIR] [--deployment one-host|multi-host] [--days N]
#       an identity CA and a separate permissions CA (one CA for both would let the holder of
#       any identity key sign permissions: the CVE-2023-24010 class), the governance signed by
#       the permissions CA, and for every role of roles.txt an identity (key, certificate valid
#       N days, default 365) and its permissions document, signed. DIR defaults to the build
#       tree's security/ (${OCTCAL_BUILD_DIR:-build}/security, where the services look first);
#       it must not exist yet (or be empty).
#   make-credentials.sh issue DIR NAME ROLE [--days N | --start YYYYMMDDHHMMSSZ --end YYYYMMDDHHMMSSZ]
#       one more identity NAME (subject CN=NAME) with the permissions of ROLE, by DIR's CAs:
#       a second operator console, a replacement, or (tests) an identity valid only in the past.
#   make-credentials.sh sign DIR IN.xml OUT.smime
#       S/MIME-signs a document with DIR's permissions CA.
#
# DIR afterwards (what octcal's participants read: services/dds/node.cc, AddSecurityProperties):
#   identity_ca.pem  permissions_ca.pem  governance.smime  deployment
#   ROLE/cert.pem  ROLE/key.pem  ROLE/permissions.smime        one folder per identity
#   private/                                                    the CAs' keys and records
# A host needs the three shared files and the folders of the roles it runs, never private/
# (keep it offline: whoever holds private/permissions_ca.key decides who may write what).
# Keys are made here and never committed. Keys are ECDSA P-256 (PKI-DH's ECDSA-SHA256).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"

die() { echo "make-credentials: $*" >&2; exit 1; }
usage() { sed -n '2,25p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//' >&2; exit 2; }
command -v openssl >/dev/null || die "openssl is not installed (Debian: apt-get install openssl)"

utc() { date -u -d "$1" +%Y%m%d%H%M%SZ; }  # openssl's certificate time
# openssl time YYYYMMDDHHMMSSZ -> the permissions document's xs:dateTime.
iso() { echo "$1" | sed -E 's/^(....)(..)(..)(..)(..)(..)Z$/\1-\2-\3T\4:\5:\6/'; }

# The openssl ca settings of DIR's CA $2 (identity | permissions).
ca_config() {
  local dir="$1" ca="$2"
  cat <<EOF
[ ca ]
default_ca = octcal_ca
[ octcal_ca ]
dir = $dir/private/$ca
database = \$dir/index.txt
serial = \$dir/serial
new_certs_dir = \$dir/issued
certificate = $dir/${ca}_ca.pem
private_key = $dir/private/${ca}_ca.key
default_md = sha256
policy = any
unique_subject = no
copy_extensions = none
email_in_dn = no
[ any ]
organizationName = supplied
commonName = supplied
[ ca_cert ]
basicConstraints = critical, CA:TRUE
keyUsage = critical, keyCertSign, cRLSign, digitalSignature
subjectKeyIdentifier = hash
[ identity ]
basicConstraints = critical, CA:FALSE
keyUsage = critical, digitalSignature, keyAgreement
subjectKeyIdentifier = hash
authorityKeyIdentifier = keyid
EOF
}

# A CA certificate that may also sign S/MIME itself (digitalSignature): the permissions CA signs
# the governance and permissions documents directly, and the plugins verify them with
# OpenSSL's purpose check, which refuses a signer limited to keyCertSign (silently, in Fast DDS).
# Self-signed through `openssl ca` for its start date: the CA is valid from START, as early as
# the identities it signs (a CA valid only from now would void their hour of clock slack).
make_ca() {  # DIR identity|permissions START END
  local dir="$1" ca="$2" start="$3" end="$4"
  mkdir -p "$dir/private/$ca/issued"
  : > "$dir/private/$ca/index.txt"
  openssl rand -hex 16 > "$dir/private/$ca/serial"
  local work
  work="$(mktemp -d)"
  ca_config "$dir" "$ca" > "$work/ca.cnf"
  openssl req -new -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -sha256 -nodes \
    -keyout "$dir/private/${ca}_ca.key" -out "$work/csr.pem" -subj "/O=octcal/CN=octcal $ca CA" 2>/dev/null &&
    openssl ca -batch -notext -selfsign -config "$work/ca.cnf" -keyfile "$dir/private/${ca}_ca.key" -extensions ca_cert \
      -startdate "$start" -enddate "$end" -in "$work/csr.pem" -out "$dir/${ca}_ca.pem" 2>"$work/ca.log" ||
    { cat "$work/ca.log" >&2; die "openssl could not make the $ca CA in $dir"; }
  chmod 600 "$dir/private/${ca}_ca.key"
  rm -rf "$work"
}

sign() {  # DIR IN OUT: S/MIME, clear text, as the DDS Security builtin plugins verify it
  local dir="$1" in="$2" out="$3"
  [[ -f "$dir/private/permissions_ca.key" ]] || die "$dir has no permissions CA key (private/permissions_ca.key)"
  openssl smime -sign -text -in "$in" -out "$out" -signer "$dir/permissions_ca.pem" \
    -inkey "$dir/private/permissions_ca.key" || die "openssl could not sign $in"
}

# The <publish>/<subscribe> blocks of ROLE from roles.txt.
rules_of() {
  local role="$1" found=0 line r kind topics
  while read -r r kind topics; do
    [[ -z "$r" || "$r" == \#* || "$r" != "$role" ]] && continue
    [[ "$kind" == publish || "$kind" == subscribe ]] || die "roles.txt: '$kind' for $role is neither publish nor subscribe"
    found=1
    printf '        <%s>\n          <topics>\n' "$kind"
    for t in $topics; do printf '            <topic>%s</topic>\n' "$t"; done
    printf '          </topics>\n        </%s>\n' "$kind"
  done < "$here/roles.txt"
  [[ $found == 1 ]] || die "roles.txt has no role '$role' (roles: $(roles | tr '\n' ' '))"
}
roles() { awk '!/^#/ && NF { print $1 }' "$here/roles.txt" | uniq; }

issue() {  # DIR NAME ROLE START END
  local dir="$1" name="$2" role="$3" start="$4" end="$5"
  [[ "$name" =~ ^[a-z0-9][a-z0-9._-]*$ ]] || die "identity name '$name' must be lower-case letters, digits, . _ -"
  [[ -e "$dir/$name" ]] && die "$dir/$name exists already"
  mkdir -p "$dir/$name"
  local work
  work="$(mktemp -d)"
  openssl req -new -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -sha256 -nodes \
    -keyout "$dir/$name/key.pem" -out "$work/csr.pem" -subj "/O=octcal/CN=$name" 2>/dev/null ||
    die "openssl could not make the key of $name"
  chmod 600 "$dir/$name/key.pem"
  ca_config "$dir" identity > "$work/ca.cnf"
  openssl ca -batch -notext -config "$work/ca.cnf" -extensions identity -startdate "$start" -enddate "$end" \
    -in "$work/csr.pem" -out "$dir/$name/cert.pem" 2>"$work/ca.log" ||
    { cat "$work/ca.log" >&2; die "openssl could not sign the certificate of $name"; }
  # The grant names the certificate's subject exactly as the plugin reads it (RFC 2253).
  local subject
  subject="$(openssl x509 -in "$dir/$name/cert.pem" -noout -subject -nameopt RFC2253 | sed 's/^subject=//')"
  local rules
  rules="$(rules_of "$role")"
  awk -v name="$name" -v subject="$subject" -v nb="$(iso "$start")" -v na="$(iso "$end")" -v rules="$rules" '
      { gsub(/@NAME@/, name); gsub(/@SUBJECT@/, subject); gsub(/@NOT_BEFORE@/, nb); gsub(/@NOT_AFTER@/, na) }
      /^@RULES@$/ { print rules; next }
      { print }' "$here/permissions.xml.in" > "$work/permissions.xml"
  sign "$dir" "$work/permissions.xml" "$dir/$name/permissions.smime"
  rm -rf "$work"
}

cmd="${1:-}"
[[ -n "$cmd" ]] || usage
shift
case "$cmd" in
  init)
    dir="" deployment=one-host days=365
    while [[ $# -gt 0 ]]; do
      case "$1" in
        --deployment) deployment="${2:-}"; shift 2 ;;
        --days) days="${2:-}"; shift 2 ;;
        -*) die "init: unknown option $1" ;;
        *) [[ -z "$dir" ]] || die "init: one folder only"; dir="$1"; shift ;;
      esac
    done
    dir="${dir:-${OCTCAL_BUILD_DIR:-$root/build}/security}"
    case "$deployment" in
      one-host) volumes=NONE ;;
      multi-host) volumes=ENCRYPT ;;
      *) die "--deployment must be one-host or multi-host, not '$deployment'" ;;
    esac
    [[ "$days" =~ ^[1-9][0-9]*$ ]] || die "--days must be a positive number of days, not '$days'"
    if [[ -e "$dir" && -n "$(ls -A "$dir")" ]]; then die "$dir exists and is not empty (remove it to make new credentials)"; fi
    mkdir -p "$dir"
    dir="$(cd "$dir" && pwd)"
    umask 077
    start="$(utc '-1 hour')"  # an hour of slack for hosts whose clocks differ a little
    end="$(utc "+$days days")"
    make_ca "$dir" identity "$start" "$(utc "+$((days + 1)) days")"
    make_ca "$dir" permissions "$start" "$(utc "+$((days + 1)) days")"
    sed "s/@VOLUMES@/$volumes/" "$here/governance.xml.in" > "$dir/private/governance.xml"
    sign "$dir" "$dir/private/governance.xml" "$dir/governance.smime"
    echo "$deployment" > "$dir/deployment"
    for role in $(roles); do issue "$dir" "$role" "$role" "$start" "$end"; done
    chmod -R go-rwx "$dir/private"
    echo "make-credentials: $deployment credentials for $(roles | wc -l) roles in $dir (valid until $(iso "$end") UTC)"
    ;;
  issue)
    [[ $# -ge 3 ]] || usage
    dir="$1" name="$2" role="$3"
    shift 3
    start="$(utc '-1 hour')" end="$(utc '+365 days')"
    while [[ $# -gt 0 ]]; do
      case "$1" in
        --days) [[ "${2:-}" =~ ^[1-9][0-9]*$ ]] || die "--days must be a positive number"; end="$(utc "+$2 days")"; shift 2 ;;
        --start) start="${2:-}"; shift 2 ;;
        --end) end="${2:-}"; shift 2 ;;
        *) die "issue: unknown option $1" ;;
      esac
    done
    for t in "$start" "$end"; do [[ "$t" =~ ^[0-9]{14}Z$ ]] || die "dates are YYYYMMDDHHMMSSZ (UTC), not '$t'"; done
    [[ -f "$dir/identity_ca.pem" ]] || die "$dir holds no credentials (make-credentials.sh init $dir)"
    dir="$(cd "$dir" && pwd)"
    umask 077
    issue "$dir" "$name" "$role" "$start" "$end"
    echo "make-credentials: identity $name (permissions of $role, $(iso "$start") to $(iso "$end") UTC) in $dir/$name"
    ;;
  sign)
    [[ $# -eq 3 ]] || usage
    sign "$1" "$2" "$3"
    ;;
  -h|--help|help) usage ;;
  *) die "unknown command '$cmd' (init, issue, sign)" ;;
esac

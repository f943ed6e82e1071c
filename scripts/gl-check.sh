#!/usr/bin/env bash
# Make sure the GL libraries for headless (EGL, Mesa software) rendering are present.
# Installs Debian's packages when they are missing and we may (root, apt-get available).
set -u
need=()
have() { ldconfig -p 2>/dev/null | grep -q "$1"; }
have libEGL.so.1 || need+=(libegl1)
anyfile() { for f in "$@"; do [ -e "$f" ] && return 0; done; return 1; }
anyfile /usr/share/glvnd/egl_vendor.d/*mesa*.json || need+=(libegl-mesa0)
anyfile /usr/lib/*/dri/swrast_dri.so /usr/lib/*/dri/kms_swrast_dri.so /usr/lib/*/dri/libdril_dri.so \
  || need+=(libgl1-mesa-dri)
have libGL.so.1 || need+=(libgl1)
have libOSMesa.so || need+=(libosmesa6)
if [ ${#need[@]} -eq 0 ]; then
  exit 0
fi
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "gl-check: installing ${need[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq >/dev/null && apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null \
    || { echo "gl-check: could not install ${need[*]}" >&2; exit 1; }
else
  echo "gl-check: missing GL packages: ${need[*]} (install them: apt-get install ${need[*]})" >&2
  exit 1
fi

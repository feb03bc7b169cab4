#!/usr/bin/env bash
# Installs what the tests need on a fresh Debian/Ubuntu machine, when missing:
#  - Mesa's software Vulkan driver (lavapipe) and the Vulkan loader, so the GPU
#    tests run without a GPU;
#  - OctoMap (library + tools), which the format tests compare against;
#  - python3 with venv, for the Python package's tests;
#  - chromium, the browser `occmap view`'s page is tested in.
# Safe to run again: it installs nothing that is already there.
set -euo pipefail

need=()
have_lavapipe() {
    ls /usr/share/vulkan/icd.d/lvp_icd*.json >/dev/null 2>&1 &&
        { ldconfig -p 2>/dev/null | grep -q 'libvulkan\.so\.1'; }
}
have_lavapipe || need+=(mesa-vulkan-drivers libvulkan1)
[ -f /usr/include/octomap/octomap.h ] || need+=(liboctomap-dev)
# graph2tree: OctoMap's own map of a scan graph, which the .bt tests compare against.
command -v graph2tree >/dev/null || need+=(octomap-tools)
command -v g++ >/dev/null || need+=(g++)
# The Python package's tests (make test-python) run in a fresh venv.
command -v python3 >/dev/null || need+=(python3)
python3 -c 'import ensurepip, venv' 2>/dev/null || need+=(python3-venv)
# `occmap view`'s page is tested in Debian's headless chromium (Playwright drives it).
command -v chromium >/dev/null || need+=(chromium)

if [ ${#need[@]} -eq 0 ]; then
    exit 0
fi
echo "install-test-deps: installing ${need[*]}" >&2
sudo=""
if [ "$(id -u)" -ne 0 ]; then
    sudo="sudo"
fi
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq "${need[@]}" >/dev/null

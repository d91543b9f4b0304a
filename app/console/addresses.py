"""Host names and web origins as the console compares them, and what --allow-host and
--allow-origin accept (argparse types). Kept apart from the guard, which needs viser, so
that the command line can check these options without importing the server.
"""

from __future__ import annotations

import argparse
import ipaddress
import re

LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1")
EVERY_ADDRESS = ("0.0.0.0", "::", "")
_LABEL = r"(?!-)[a-z0-9-]{1,63}(?<!-)"
_HOST_NAME = re.compile(rf"{_LABEL}(\.{_LABEL})*\.?")
_ORIGIN = re.compile(r"(https?)://(\[[^\]]+\]|[^:/?#@\[\]]+)(?::(\d{1,5}))?")


def allowed_host(text: str) -> str:
    """A host name or IP address browsers may reach the console by, as the guard compares it."""
    name = host_name(text)
    if not _valid_host(name):
        raise argparse.ArgumentTypeError(f"must be a host name or address, like lab-pc or 192.168.1.20, got {text!r}")
    return canonical(name)


def allowed_origin(text: str) -> str:
    """A web origin (scheme://host[:port]) whose pages may use the console, as the guard compares it."""
    match = _ORIGIN.fullmatch(text.strip().lower())
    if match is None or not _valid_host(host_name(match[2])) or (match[3] is not None and not 0 < int(match[3]) < 65536):
        raise argparse.ArgumentTypeError(f"must be an origin like http://lab-pc:8080, got {text!r}")
    return match[0]


def host_name(text: str) -> str:
    """A host as compared: lower case, an IPv6 address without its brackets."""
    text = text.strip().lower()
    return text[1:-1] if text.startswith("[") and text.endswith("]") else text


def canonical(name: str) -> str:
    """A host as compared: an address in its standard form, a name without a final dot."""
    try:
        return str(ipaddress.ip_address(name))
    except ValueError:
        return name.rstrip(".")


def is_address(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


def _valid_host(name: str) -> bool:
    return is_address(name) or _HOST_NAME.fullmatch(name) is not None

"""Who may operate the console: everyone on loopback; elsewhere only those who gave the token."""

from __future__ import annotations

import threading

import pytest

from app.access import Access, needs_token, new_token


@pytest.mark.parametrize("host", ["127.0.0.1", "localhost", "::1"])
def test_loopback_needs_no_token(host):
    assert not needs_token(host)


@pytest.mark.parametrize("host", ["0.0.0.0", "192.168.1.20", "::", "lab.example.org", "127.0.0.2"])
def test_other_hosts_need_a_token(host):
    assert needs_token(host)


def test_tokens_are_long_random_and_url_safe():
    tokens = {new_token() for _ in range(50)}
    assert len(tokens) == 50
    assert all(len(t) >= 16 and t.replace("-", "").replace("_", "").isalnum() for t in tokens)


def test_without_a_token_everyone_operates():
    access = Access(None)
    assert access.may_operate(0) and access.may_operate(99)
    assert access.grant(5, "anything") and access.grant(5, None)


def test_with_a_token_only_those_who_gave_it():
    access = Access("s3cret-token")
    assert not access.may_operate(1)
    for wrong in ("", "s3cret", "s3cret-token ", "S3CRET-TOKEN", None, 12, b"s3cret-token", ["s3cret-token"]):
        assert access.grant(1, wrong) is False
    assert not access.may_operate(1)
    assert access.grant(1, "s3cret-token") is True
    assert access.may_operate(1) and not access.may_operate(2)  # per client


def test_forget_on_disconnect():
    access = Access("tok")
    access.grant(3, "tok")
    access.forget(3)
    assert not access.may_operate(3)
    access.forget(42)  # unknown clients: nothing happens
    assert not access.may_operate(42)


def test_grants_from_many_threads():
    access = Access("tok")
    threads = [threading.Thread(target=access.grant, args=(i, "tok" if i % 2 else "no")) for i in range(40)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert [access.may_operate(i) for i in range(40)] == [bool(i % 2) for i in range(40)]

"""Who may operate the console: everyone on loopback; elsewhere only those who gave the token,
and guessing it is slow."""

from __future__ import annotations

import threading

import pytest

from pushlab.app.console.access import FIRST_DELAY, LOCKOUT, MAX_DELAY, Access, TokenRefused, delay, needs_token, new_token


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


# -- guessing is slow ---------------------------------------------------------------------------


def wrong(access: Access, client_id: int, address: str | None = "10.0.0.7") -> float:
    """One wrong token, checked as the panel checks it; the wait it was given."""
    wait = access.begin_check(client_id, address)
    assert access.grant(client_id, "wrong", address) is False
    return wait


def test_each_wrong_token_doubles_the_wait_before_the_next_check():
    access = Access("the-operator-token")
    waits = [wrong(access, 1) for _ in range(9)]
    assert waits == [0.0, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 30.0, 30.0]


def test_the_count_follows_the_address_across_connections_and_each_connection_alone():
    access = Access("the-operator-token")
    for client_id in range(3):  # a new connection each time, from one address
        wrong(access, client_id)
    assert access.begin_check(3, "10.0.0.7") == 2.0
    access.forget(3)
    assert access.begin_check(4, "10.0.0.8") == 0.0  # another address
    access.forget(4)
    wrong(access, 5, None)  # address unknown: the connection's own count
    assert access.begin_check(5, None) == 0.5


def test_ten_wrong_tokens_lock_the_address_out_even_for_the_right_token(caplog):
    access = Access("the-operator-token")
    for _ in range(LOCKOUT):
        wrong(access, 1)
    assert caplog.messages == ["console: 10 wrong operator tokens from 10.0.0.7: locked out until the console restarts"]
    for client_id in (1, 2):
        with pytest.raises(TokenRefused, match="^10 wrong tokens from 10.0.0.7: locked out until the console restarts$"):
            access.begin_check(client_id, "10.0.0.7")
        assert access.grant(client_id, "the-operator-token", "10.0.0.7") is False
    assert access.grant(3, "the-operator-token", "10.0.0.9") is True  # other addresses are not locked out


def test_one_check_at_a_time_per_connection_and_per_address():
    access = Access("the-operator-token")
    access.begin_check(1, "10.0.0.7")
    for client_id in (1, 2):
        with pytest.raises(TokenRefused, match="under way"):
            access.begin_check(client_id, "10.0.0.7")
    assert access.begin_check(3, "10.0.0.8") == 0.0
    access.forget(1)  # it left while its check waited: the address may check again
    assert access.begin_check(2, "10.0.0.7") == 0.0


def test_the_right_token_clears_the_count():
    access = Access("the-operator-token")
    for _ in range(3):
        wrong(access, 1)
    assert access.begin_check(1, "10.0.0.7") == 2.0
    assert access.grant(1, "the-operator-token", "10.0.0.7") is True
    assert access.begin_check(2, "10.0.0.7") == 0.0


def test_delay_is_capped():
    assert [delay(n) for n in (0, 1, 2, 6, 7, 100)] == [0.0, FIRST_DELAY, 2 * FIRST_DELAY, 16.0, MAX_DELAY, MAX_DELAY]

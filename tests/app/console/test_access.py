"""Who may operate the console: everyone on loopback; elsewhere only those who gave the token,
and guessing it is slow."""

from __future__ import annotations

import threading

import pytest

from pushlab.app.console.access import FIRST_DELAY, LOCKOUT, MAX_DELAY, MEMORY_S, Access, TokenRefused, delay, needs_token, new_token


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


class Clock:
    """A clock the test moves."""

    def __init__(self):
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def test_each_connection_counts_alone_below_the_lockout():
    access = Access("the-operator-token")
    for client_id in range(3):  # three connections from one address, a wrong token each
        wrong(access, client_id)
    assert access.begin_check(0, "10.0.0.7") == 0.5  # the first connection's own count
    assert access.begin_check(3, "10.0.0.7") == 0.0  # a new one starts afresh, below the lockout
    wrong(access, 5, None)  # address unknown: the connection's own count
    assert access.begin_check(5, None) == 0.5


def test_ten_wrong_tokens_from_an_address_lock_it_out_a_new_connection_too(caplog):
    access = Access("the-operator-token")
    for client_id in range(LOCKOUT):  # a new connection for each guess gains nothing
        assert wrong(access, client_id) == 0.0
    assert caplog.messages == [
        "console: 10 wrong operator tokens from 10.0.0.7 within 10 minutes: every token check from there now waits 30 s "
        "(the right token still unlocks) until 10 minutes pass without so many; to shut a guesser out at once, "
        "restart the console with a new token (--token, or none for a new random one)"
    ]
    assert wrong(access, 99) == MAX_DELAY
    assert wrong(access, 100) == MAX_DELAY
    assert len(caplog.messages) == 1  # said once, as the lock-out began
    assert access.begin_check(200, "10.0.0.9") == 0.0  # other addresses are not locked out


def test_the_right_token_is_never_refused_whoever_guesses_at_its_address():
    access = Access("the-operator-token")
    for _ in range(3 * LOCKOUT):
        wrong(access, 1)  # a watcher at the operator's address, guessing
    watcher_wait = access.begin_check(1, "10.0.0.7")  # ... and its check is under way
    assert watcher_wait == MAX_DELAY
    operator_wait = access.begin_check(2, "10.0.0.7")  # the operator's, meanwhile: waits, not refused
    assert operator_wait == MAX_DELAY
    assert access.grant(2, "the-operator-token", "10.0.0.7") is True
    assert access.may_operate(2) and not access.may_operate(1)
    assert access.grant(1, "wrong", "10.0.0.7") is False


def test_a_lockout_expires():
    clock = Clock()
    access = Access("the-operator-token", clock=clock)
    for client_id in range(LOCKOUT):
        wrong(access, client_id)
        clock.now += 1.0
    assert access.begin_check(50, "10.0.0.7") == MAX_DELAY
    access.forget(50)
    clock.now += MEMORY_S - LOCKOUT + 1.0  # the oldest of the ten wrong tokens is forgotten
    assert access.begin_check(51, "10.0.0.7") == 0.0
    access.forget(51)
    clock.now += 5.0
    wrong(access, 52)  # one more: the last ten span more than MEMORY_S
    assert access.begin_check(53, "10.0.0.7") == 0.0


def test_one_check_at_a_time_per_connection_only():
    access = Access("the-operator-token")
    access.begin_check(1, "10.0.0.7")
    with pytest.raises(TokenRefused, match="^this browser's token check is under way: the token in the field is checked when it ends$"):
        access.begin_check(1, "10.0.0.7")
    assert access.begin_check(2, "10.0.0.7") == 0.0  # another browser at the same address checks at once
    access.forget(1)  # it left while its check waited: it may check again
    assert access.begin_check(1, "10.0.0.7") == 0.0


def test_the_right_token_clears_the_connections_count():
    access = Access("the-operator-token")
    for _ in range(3):
        wrong(access, 1)
    assert access.begin_check(1, "10.0.0.7") == 2.0
    assert access.grant(1, "the-operator-token", "10.0.0.7") is True
    assert access.begin_check(1, "10.0.0.7") == 0.0


def test_delay_is_capped():
    assert [delay(n) for n in (0, 1, 2, 6, 7, 100)] == [0.0, FIRST_DELAY, 2 * FIRST_DELAY, 16.0, MAX_DELAY, MAX_DELAY]

//! The secrets of people's accounts: passwords hashed with Argon2id (its
//! default parameters, a random salt, the PHC string stored), and the
//! random secrets of logins and tokens, stored as their SHA-256 (256 random
//! bits need no slow hash). The one place that makes or checks them.

use argon2::Argon2;
use argon2::password_hash::phc::PasswordHash;
use argon2::password_hash::{PasswordHasher, PasswordVerifier};
use sha2::{Digest, Sha256};

/// The shortest password an account takes.
pub const MIN_PASSWORD: usize = 8;
/// The longest (bytes): a hash's work is bounded.
pub const MAX_PASSWORD: usize = 256;
/// What a person's name may be: what the audit and a trial's end show.
pub const NAME_PATTERN: &str = "^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$";

/// Why a name or a password is refused.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum AccountError {
    #[error(
        "a user's name is 1 to 64 letters, digits, '.', '_' or '-', starting with a letter or digit"
    )]
    Name,
    #[error("a password is {MIN_PASSWORD} to {MAX_PASSWORD} bytes long")]
    PasswordLength,
    #[error("the password could not be hashed: {0}")]
    Hash(String),
}

/// `name` as an account's name.
///
/// # Errors
/// Not 1 to 64 of `[A-Za-z0-9._-]`, starting with a letter or digit.
pub fn check_name(name: &str) -> Result<(), AccountError> {
    let mut chars = name.chars();
    let first_ok = chars.next().is_some_and(|c| c.is_ascii_alphanumeric());
    let rest_ok = chars.all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'));
    if first_ok && rest_ok && name.len() <= 64 {
        Ok(())
    } else {
        Err(AccountError::Name)
    }
}

/// The Argon2id hash of `password` (a PHC string, `$argon2id$v=19$…`).
///
/// # Errors
/// A password shorter than [`MIN_PASSWORD`] or longer than
/// [`MAX_PASSWORD`]; no randomness for the salt.
pub fn hash_password(password: &str) -> Result<String, AccountError> {
    if !(MIN_PASSWORD..=MAX_PASSWORD).contains(&password.len()) {
        return Err(AccountError::PasswordLength);
    }
    Argon2::default()
        .hash_password(password.as_bytes())
        .map(|h| h.to_string())
        .map_err(|e| AccountError::Hash(e.to_string()))
}

/// Whether `password` is the one `hash` was made of. A hash that cannot be
/// read matches nothing; a password too long to be anyone's is not hashed.
pub fn verify_password(password: &str, hash: &str) -> bool {
    if password.len() > MAX_PASSWORD {
        return false;
    }
    PasswordHash::new(hash).is_ok_and(|h| {
        Argon2::default()
            .verify_password(password.as_bytes(), &h)
            .is_ok()
    })
}

/// A new random secret (256 bits, as 64 hex digits), with `prefix` so that
/// a leaked one says what it is (`silc_u_` a user's token, `silc_s_` a
/// login).
///
/// # Panics
/// The system has no randomness (nothing here could be kept secret).
pub fn new_secret(prefix: &str) -> String {
    let mut bytes = [0u8; 32];
    getrandom::fill(&mut bytes).expect("the system's random numbers");
    format!("{prefix}{}", hex(&bytes))
}

/// What is stored of a secret: its SHA-256, in hex.
pub fn secret_hash(secret: &str) -> String {
    hex(&Sha256::digest(secret.as_bytes()))
}

fn hex(bytes: &[u8]) -> String {
    use std::fmt::Write;
    bytes.iter().fold(String::new(), |mut s, b| {
        let _ = write!(s, "{b:02x}");
        s
    })
}

/// The prefix of a user's API token.
pub const TOKEN_PREFIX: &str = "silc_u_";
/// The prefix of a browser login's secret.
pub const LOGIN_PREFIX: &str = "silc_s_";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_password_is_hashed_with_argon2id_and_checked_against_its_hash() {
        let h = hash_password("correct horse").unwrap();
        assert!(h.starts_with("$argon2id$v=19$"), "{h}");
        assert!(!h.contains("correct horse"));
        assert!(verify_password("correct horse", &h));
        assert!(!verify_password("correct hors", &h));
        assert!(!verify_password("correct horse", "not a hash"));
        // Salted: the same password twice, two hashes.
        assert_ne!(h, hash_password("correct horse").unwrap());
        assert_eq!(hash_password("short"), Err(AccountError::PasswordLength));
        assert_eq!(
            hash_password(&"x".repeat(MAX_PASSWORD + 1)),
            Err(AccountError::PasswordLength)
        );
    }

    #[test]
    fn secrets_are_random_and_stored_as_their_hash() {
        let a = new_secret(TOKEN_PREFIX);
        let b = new_secret(TOKEN_PREFIX);
        assert_ne!(a, b);
        assert_eq!(a.len(), TOKEN_PREFIX.len() + 64);
        assert_eq!(secret_hash(&a), secret_hash(&a));
        assert_ne!(secret_hash(&a), secret_hash(&b));
        assert_eq!(
            secret_hash("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn names_are_plain() {
        for ok in ["ana", "B.Smith", "op-2", "x_1"] {
            assert_eq!(check_name(ok), Ok(()), "{ok}");
        }
        for bad in ["", "-ana", "ana smith", "ana<script>", &"a".repeat(65), "é"] {
            assert_eq!(check_name(bad), Err(AccountError::Name), "{bad}");
        }
    }
}

//! People: accounts with a role, the browser's logins and the scripts'
//! tokens. The storage keeps what the server hands it — a password's
//! Argon2id hash, the SHA-256 of a login's or a token's secret — and never
//! a secret itself; every lookup checks the account is enabled, so that
//! disabling one stops its logins and tokens at once on every server.

use std::time::Duration;

use serde::Serialize;
use sqlx::FromRow;

use crate::{Result, Storage, StorageError, not_found, timestamp_after};

/// What a person may do, each role all of the one before it: a *viewer*
/// reads; an *operator* also runs, stops, pushes and discards trials; an
/// *engineer* also creates and changes sessions and obstacles, accepts,
/// exports and runs sweeps; an *admin* also registers robots and manages
/// people.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    Viewer,
    Operator,
    Engineer,
    Admin,
}

impl Role {
    pub const ALL: [Role; 4] = [Role::Viewer, Role::Operator, Role::Engineer, Role::Admin];

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Viewer => "viewer",
            Self::Operator => "operator",
            Self::Engineer => "engineer",
            Self::Admin => "admin",
        }
    }

    /// # Errors
    /// Not one of `viewer`, `operator`, `engineer`, `admin`.
    pub fn parse(text: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|r| r.as_str() == text)
            .ok_or_else(|| StorageError::Conflict {
                code: "invalid",
                message: format!("no role {text:?}: one of viewer, operator, engineer, admin"),
            })
    }
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// An account (never its password's hash: [`Storage::password_hash`]).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct User {
    pub id: i64,
    pub name: String,
    pub role: Role,
    pub created_at: String,
    /// When it was disabled (its logins and tokens refused since).
    pub disabled_at: Option<String>,
}

#[derive(FromRow)]
struct UserRow {
    id: i64,
    name: String,
    role: String,
    created_at: String,
    disabled_at: Option<String>,
}

/// A login's account, with when the login expires.
#[derive(FromRow)]
struct LoginRow {
    #[sqlx(flatten)]
    user: UserRow,
    expires_at: String,
}

impl TryFrom<UserRow> for User {
    type Error = StorageError;
    fn try_from(r: UserRow) -> Result<Self> {
        Ok(Self {
            id: r.id,
            name: r.name,
            role: Role::parse(&r.role)?,
            created_at: r.created_at,
            disabled_at: r.disabled_at,
        })
    }
}

/// A script's token (never its secret, which is shown once).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, FromRow)]
pub struct TokenRow {
    pub id: i64,
    pub label: String,
    pub created_at: String,
    pub revoked_at: Option<String>,
}

impl Storage {
    /// A new account.
    ///
    /// # Errors
    /// `Conflict` (`name_taken`) where the name is someone's; a database
    /// error.
    pub async fn add_user(&self, name: &str, role: Role, password_hash: &str) -> Result<User> {
        // Names are told apart whatever their case: `Ana` beside `ana`
        // would be two people the audit cannot tell apart.
        let taken: Option<(String,)> = crate::on!(self, pool => sqlx::query_as(
            "SELECT name FROM users WHERE LOWER(name) = LOWER($1)",
        )
        .bind(name)
        .fetch_optional(pool)
        .await?);
        if let Some((other,)) = taken {
            return Err(StorageError::Conflict {
                code: "name_taken",
                message: format!("there is already a user named {other:?}"),
            });
        }
        let row: Option<UserRow> = crate::on!(self, pool => sqlx::query_as(
            "INSERT INTO users (name, role, password_hash, created_at) VALUES ($1, $2, $3, $4)
             ON CONFLICT (name) DO NOTHING
             RETURNING id, name, role, created_at, disabled_at",
        )
        .bind(name)
        .bind(role.as_str())
        .bind(password_hash)
        .bind(crate::now())
        .fetch_optional(pool)
        .await?);
        row.ok_or_else(|| StorageError::Conflict {
            code: "name_taken",
            message: format!("there is already a user named {name:?}"),
        })?
        .try_into()
    }

    /// Every account, by name.
    ///
    /// # Errors
    /// A database error.
    pub async fn users(&self) -> Result<Vec<User>> {
        let rows: Vec<UserRow> = crate::on!(self, pool => sqlx::query_as(
            "SELECT id, name, role, created_at, disabled_at FROM users ORDER BY name",
        )
        .fetch_all(pool)
        .await?);
        rows.into_iter().map(User::try_from).collect()
    }

    /// Whether any account exists (with none, a station on loopback
    /// without a token is open).
    ///
    /// # Errors
    /// A database error.
    pub async fn any_users(&self) -> Result<bool> {
        let found: Option<(i64,)> = crate::on!(self, pool => sqlx::query_as("SELECT id FROM users LIMIT 1")
            .fetch_optional(pool)
            .await?);
        Ok(found.is_some())
    }

    /// The account named `name`.
    ///
    /// # Errors
    /// No such user, a database error.
    pub async fn user(&self, name: &str) -> Result<User> {
        let row: Option<UserRow> = crate::on!(self, pool => sqlx::query_as(
            "SELECT id, name, role, created_at, disabled_at FROM users WHERE name = $1",
        )
        .bind(name)
        .fetch_optional(pool)
        .await?);
        row.ok_or_else(|| not_found("user", name))?.try_into()
    }

    /// The password hash of enabled account `name`, with the account: what
    /// a login checks. `None` for no such account, or a disabled one.
    ///
    /// # Errors
    /// A database error.
    pub async fn password_hash(&self, name: &str) -> Result<Option<(User, String)>> {
        let row: Option<(String,)> = crate::on!(self, pool => sqlx::query_as(
            "SELECT password_hash FROM users WHERE name = $1 AND disabled_at IS NULL",
        )
        .bind(name)
        .fetch_optional(pool)
        .await?);
        match row {
            Some((hash,)) => Ok(Some((self.user(name).await?, hash))),
            None => Ok(None),
        }
    }

    /// A new password (its hash) for `name`; its logins end.
    ///
    /// # Errors
    /// No such user, a database error.
    pub async fn set_password(&self, name: &str, password_hash: &str) -> Result<()> {
        let user = self.user(name).await?;
        crate::on!(self, pool => {
            let mut tx = crate::Begin::write(pool).await?;
            sqlx::query("UPDATE users SET password_hash = $1 WHERE id = $2")
                .bind(password_hash)
                .bind(user.id)
                .execute(&mut *tx)
                .await?;
            sqlx::query("UPDATE user_logins SET ended_at = $1 WHERE user_id = $2 AND ended_at IS NULL")
                .bind(crate::now())
                .bind(user.id)
                .execute(&mut *tx)
                .await?;
            tx.commit().await?;
        });
        Ok(())
    }

    /// A new role for `name`.
    ///
    /// # Errors
    /// No such user, a database error.
    pub async fn set_role(&self, name: &str, role: Role) -> Result<User> {
        let user = self.user(name).await?;
        crate::on!(self, pool => sqlx::query("UPDATE users SET role = $1 WHERE id = $2")
            .bind(role.as_str())
            .bind(user.id)
            .execute(pool)
            .await
            .map(|_| ()))?;
        self.user(name).await
    }

    /// Disables account `name` (its logins ended, its tokens refused from
    /// now on, on every server), or enables it again: its tokens work
    /// again, its old logins stay ended.
    ///
    /// # Errors
    /// No such user, a database error.
    pub async fn set_disabled(&self, name: &str, disabled: bool) -> Result<User> {
        let user = self.user(name).await?;
        let at = disabled.then(crate::now);
        crate::on!(self, pool => {
            let mut tx = crate::Begin::write(pool).await?;
            sqlx::query("UPDATE users SET disabled_at = $1 WHERE id = $2")
                .bind(&at)
                .bind(user.id)
                .execute(&mut *tx)
                .await?;
            if disabled {
                sqlx::query("UPDATE user_logins SET ended_at = $1 WHERE user_id = $2 AND ended_at IS NULL")
                    .bind(&at)
                    .bind(user.id)
                    .execute(&mut *tx)
                    .await?;
            }
            tx.commit().await?;
        });
        self.user(name).await
    }

    /// A browser's login for `user_id`, its secret's hash `secret_hash`,
    /// valid for `ttl`.
    ///
    /// # Errors
    /// A database error.
    pub async fn begin_login(&self, user_id: i64, secret_hash: &str, ttl: Duration) -> Result<()> {
        crate::on!(self, pool => sqlx::query(
            "INSERT INTO user_logins (user_id, secret_hash, created_at, expires_at) VALUES ($1, $2, $3, $4)",
        )
        .bind(user_id)
        .bind(secret_hash)
        .bind(crate::now())
        .bind(timestamp_after(ttl))
        .execute(pool)
        .await
        .map(|_| ()))?;
        Ok(())
    }

    /// Ends the login whose secret hashes to `secret_hash` (a logout).
    ///
    /// # Errors
    /// A database error.
    pub async fn end_login(&self, secret_hash: &str) -> Result<()> {
        crate::on!(self, pool => sqlx::query(
            "UPDATE user_logins SET ended_at = $1 WHERE secret_hash = $2 AND ended_at IS NULL",
        )
        .bind(crate::now())
        .bind(secret_hash)
        .execute(pool)
        .await
        .map(|_| ()))?;
        Ok(())
    }

    /// The enabled account whose login (not ended, not expired) has the
    /// secret hashing to `secret_hash`. A login in use is kept: its expiry
    /// moves to `ttl` from now (written at most once a minute), so that a
    /// page open at the robot never finds its login ended mid-shift.
    ///
    /// # Errors
    /// A database error.
    pub async fn login_user(&self, secret_hash: &str, ttl: Duration) -> Result<Option<User>> {
        let now = crate::now();
        let row: Option<LoginRow> = crate::on!(self, pool => sqlx::query_as(
            "SELECT u.id, u.name, u.role, u.created_at, u.disabled_at, l.expires_at
             FROM user_logins l JOIN users u ON u.id = l.user_id
             WHERE l.secret_hash = $1 AND l.ended_at IS NULL AND l.expires_at > $2
               AND u.disabled_at IS NULL",
        )
        .bind(secret_hash)
        .bind(&now)
        .fetch_optional(pool)
        .await?);
        let Some(row) = row else { return Ok(None) };
        let renewed = timestamp_after(ttl.saturating_sub(Duration::from_secs(60)));
        if row.expires_at < renewed {
            crate::on!(self, pool => sqlx::query(
                "UPDATE user_logins SET expires_at = $1 WHERE secret_hash = $2 AND ended_at IS NULL",
            )
            .bind(timestamp_after(ttl))
            .bind(secret_hash)
            .execute(pool)
            .await
            .map(|_| ()))?;
        }
        row.user.try_into().map(Some)
    }

    /// The enabled account whose token (not revoked) has the secret hashing
    /// to `secret_hash`.
    ///
    /// # Errors
    /// A database error.
    pub async fn token_user(&self, secret_hash: &str) -> Result<Option<User>> {
        let row: Option<UserRow> = crate::on!(self, pool => sqlx::query_as(
            "SELECT u.id, u.name, u.role, u.created_at, u.disabled_at
             FROM user_tokens t JOIN users u ON u.id = t.user_id
             WHERE t.secret_hash = $1 AND t.revoked_at IS NULL AND u.disabled_at IS NULL",
        )
        .bind(secret_hash)
        .fetch_optional(pool)
        .await?);
        row.map(User::try_from).transpose()
    }

    /// A new token for `name`'s scripts (its secret's hash), labelled.
    ///
    /// # Errors
    /// No such user, a database error.
    pub async fn add_token(&self, name: &str, secret_hash: &str, label: &str) -> Result<TokenRow> {
        let user = self.user(name).await?;
        Ok(crate::on!(self, pool => sqlx::query_as(
            "INSERT INTO user_tokens (user_id, secret_hash, label, created_at) VALUES ($1, $2, $3, $4)
             RETURNING id, label, created_at, revoked_at",
        )
        .bind(user.id)
        .bind(secret_hash)
        .bind(label)
        .bind(crate::now())
        .fetch_one(pool)
        .await?))
    }

    /// `name`'s tokens, oldest first.
    ///
    /// # Errors
    /// No such user, a database error.
    pub async fn tokens(&self, name: &str) -> Result<Vec<TokenRow>> {
        let user = self.user(name).await?;
        Ok(crate::on!(self, pool => sqlx::query_as(
            "SELECT id, label, created_at, revoked_at FROM user_tokens WHERE user_id = $1 ORDER BY id",
        )
        .bind(user.id)
        .fetch_all(pool)
        .await?))
    }

    /// Revokes token `id` of `name` (refused from now on, everywhere). A
    /// token revoked before keeps its first revocation's time.
    ///
    /// # Errors
    /// No such user or token of theirs, a database error.
    pub async fn revoke_token(&self, name: &str, id: i64) -> Result<TokenRow> {
        let user = self.user(name).await?;
        let row: Option<TokenRow> = crate::on!(self, pool => sqlx::query_as(
            "UPDATE user_tokens SET revoked_at = COALESCE(revoked_at, $1) WHERE id = $2 AND user_id = $3
             RETURNING id, label, created_at, revoked_at",
        )
        .bind(crate::now())
        .bind(id)
        .bind(user.id)
        .fetch_optional(pool)
        .await?);
        row.ok_or_else(|| not_found("token", id))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roles_are_ordered_and_named() {
        assert!(
            Role::Viewer < Role::Operator
                && Role::Operator < Role::Engineer
                && Role::Engineer < Role::Admin
        );
        for r in Role::ALL {
            assert_eq!(Role::parse(r.as_str()).unwrap(), r);
        }
        assert!(Role::parse("root").is_err());
    }
}
